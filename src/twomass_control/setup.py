"""twomass_control: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import Extension, find_packages, setup

setup(
    name="twomass_control",
    version="0.2.0",
    description=("PI speed controller with shaft-torque and speed-difference feedbacks (eqs. 5-9)"),
    packages=find_packages(include=["twomass_control", "twomass_control.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "*.h", "py.typed"]},
    install_requires=[
        "twomass_common",
        "numpy",
    ],
    # Like the plant's kernel: a plain shared library loaded with ctypes, no fast-math, so
    # runs repeat to the bit. It includes nothing of twomass_plant.
    ext_modules=[Extension("twomass_control._kernels",
                           sources=["twomass_control/csrc/control_kernels.c"],
                           depends=["twomass_control/csrc/control_kernels.h"],
                           extra_compile_args=["-O2", "-fno-fast-math", "-ffp-contract=off"],
                           libraries=["m"])],
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_control"]),
                ("share/twomass_control", ["package.xml"])],
    zip_safe=False,
)
