"""Builds the C kernel (a plain shared library loaded with ctypes, no Python C API)."""

from setuptools import Extension, setup

setup(ext_modules=[Extension("twomass_plant._twomass_kernels",
                             sources=["twomass_plant/csrc/twomass_kernels.c"],
                             extra_compile_args=["-O2", "-fno-fast-math", "-ffp-contract=off"],
                             libraries=["m"])])
