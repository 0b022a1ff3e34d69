"""The compiled C kernel of the plant (``csrc/plant_kernels.c``), loaded with ctypes.

Built by ``pip install`` of this package (``setup.py``); a plain shared library, so its
load costs milliseconds where a JIT would cost a second per process.

``PlantStruct`` is ``struct tm_plant_params`` of ``csrc/plant_kernels.h``. It is built
here, and only here, from the fields of ``PlantParams``: the kernel's fields are the
dataclass's fields in the dataclass's order, less those the kernel does not read.
"""

from __future__ import annotations

import ctypes
import dataclasses
import importlib.machinery
from pathlib import Path

import numpy as np

from twomass_plant.params import PlantParams

__all__ = ["LIB", "NOT_IN_KERNEL", "PlantStruct", "plant_struct", "ptr"]

_D = ctypes.c_double
_P = ctypes.POINTER(ctypes.c_double)

# Applied in Python, not in C: the torque noise is drawn by numpy (plant.noise_sequence).
NOT_IN_KERNEL = ("me_noise", "seed")
# Python type of a dataclass field -> the C type of its struct member (int64_t for int).
CTYPES: dict[type, type] = {float: ctypes.c_double, int: ctypes.c_int64}


def _load(name: str) -> ctypes.CDLL:
    here = Path(__file__).parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        lib = here / f"{name}{suffix}"
        if lib.exists():
            return ctypes.CDLL(str(lib))
    raise ImportError(f"the twomass C kernel is not built in {here}: run 'make venv' (or "
                      "'pip install -e src/twomass_plant') to build it")


_KERNEL_FIELDS = [f for f in dataclasses.fields(PlantParams) if f.name not in NOT_IN_KERNEL]


class PlantStruct(ctypes.Structure):
    """``struct tm_plant_params``: the PlantParams fields the kernel reads, same order."""

    _fields_ = [(f.name, CTYPES[type(f.default)]) for f in _KERNEL_FIELDS]


def plant_struct(params: PlantParams) -> PlantStruct:
    """The kernel's parameter block of ``params`` (values copied unchanged)."""
    return PlantStruct(*(getattr(params, f.name) for f in _KERNEL_FIELDS))


LIB = _load("_kernels")
_S = ctypes.POINTER(PlantStruct)
LIB.tm_plant_params_size.argtypes = []
LIB.tm_plant_params_size.restype = ctypes.c_size_t
if LIB.tm_plant_params_size() != ctypes.sizeof(PlantStruct):
    raise ImportError(f"the plant kernel's struct tm_plant_params has "
                      f"{LIB.tm_plant_params_size()} bytes, PlantStruct "
                      f"{ctypes.sizeof(PlantStruct)}: rebuild it with "
                      "'pip install -e src/twomass_plant'")
LIB.tm_shaft_torque.argtypes = [_D, _D]
LIB.tm_shaft_torque.restype = _D
LIB.tm_load_torque.argtypes = [_D, _D, _D, _D]
LIB.tm_load_torque.restype = _D
LIB.tm_encoder_count.argtypes = [_D, _D]
LIB.tm_encoder_count.restype = _D
LIB.tm_f.argtypes = [_D, _P, _P, _S, _P]
LIB.tm_f.restype = None
LIB.tm_advance.argtypes = [_P, _D, _D, _D, _S]
LIB.tm_advance.restype = None
LIB.tm_outputs.argtypes = [_P, _P, _D, _D, _D, _S, _P, _P]
LIB.tm_outputs.restype = None
# control and ctrl are a tm_control_fn and its opaque parameter block (see the header).
LIB.tm_closed_loop.argtypes = [_P, _P, _S, _P, ctypes.c_void_p, ctypes.c_void_p, _P, _P, _P,
                               _P, ctypes.c_long, ctypes.c_int, _P, _P, _P]
LIB.tm_closed_loop.restype = ctypes.c_long


def ptr(a: np.ndarray) -> ctypes._Pointer[ctypes.c_double]:
    """Pointer to the data of a C-contiguous float64 array (checked: the kernel trusts it)."""
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise TypeError("kernel arrays must be C-contiguous float64")
    return a.ctypes.data_as(_P)
