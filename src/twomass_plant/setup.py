"""Builds the C kernel (a plain shared library loaded with ctypes, no Python C API).

Metadata lives in pyproject.toml; the data files are what colcon (ament_python) needs.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[Extension("twomass_plant._twomass_kernels",
                           sources=["twomass_plant/csrc/twomass_kernels.c"],
                           extra_compile_args=["-O2", "-fno-fast-math", "-ffp-contract=off"],
                           libraries=["m"])],
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_plant"]),
                ("share/twomass_plant", ["package.xml"])],
)
