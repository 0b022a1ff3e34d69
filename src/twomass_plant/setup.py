"""twomass_plant: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import Extension, find_packages, setup

setup(
    name="twomass_plant",
    version="0.2.0",
    description=("Two-mass plant (eqs. 1-4): shaft, backlash, friction, torque loop, encoders"),
    packages=find_packages(include=["twomass_plant", "twomass_plant.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "*.h", "py.typed"]},
    install_requires=[
        "twomass_common",
        "numpy",
    ],
    # A plain shared library loaded with ctypes (no Python C API); no fast-math, so
    # runs repeat to the bit.
    ext_modules=[Extension("twomass_plant._kernels",
                           sources=["twomass_plant/csrc/plant_kernels.c"],
                           depends=["twomass_plant/csrc/plant_kernels.h"],
                           extra_compile_args=["-O2", "-fno-fast-math", "-ffp-contract=off"],
                           libraries=["m"])],
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_plant"]),
                ("share/twomass_plant", ["package.xml"])],
    zip_safe=False,
)
