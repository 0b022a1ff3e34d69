"""The compiled C kernel (``csrc/plant_kernels.c``), loaded with ctypes.

Built by ``pip install`` of this package (``setup.py``); a plain shared library, so its
load costs milliseconds where a JIT would cost a second per process.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
from pathlib import Path

import numpy as np

__all__ = ["LIB", "ptr"]

_D = ctypes.c_double
_P = ctypes.POINTER(ctypes.c_double)


def _load() -> ctypes.CDLL:
    here = Path(__file__).parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        lib = here / f"_kernels{suffix}"
        if lib.exists():
            return ctypes.CDLL(str(lib))
    raise ImportError(f"the twomass C kernel is not built in {here}: run 'make venv' (or "
                      "'pip install -e src/twomass_plant') to build it")


LIB = _load()
LIB.tm_shaft_torque.argtypes = [_D, _D]
LIB.tm_shaft_torque.restype = _D
LIB.tm_load_torque.argtypes = [_D, _D, _D, _D]
LIB.tm_load_torque.restype = _D
LIB.tm_encoder_count.argtypes = [_D, _D]
LIB.tm_encoder_count.restype = _D
LIB.tm_f.argtypes = [_D, _P, _P, _P, _P]
LIB.tm_f.restype = None
LIB.tm_advance.argtypes = [_P, _D, _D, _D, _P]
LIB.tm_advance.restype = None
LIB.tm_outputs.argtypes = [_P, _P, _D, _D, _D, _P, _P, _P]
LIB.tm_outputs.restype = None
LIB.tm_control_step.argtypes = [_P, _P, _D, _D, _D, _D]
LIB.tm_control_step.restype = _D
LIB.tm_closed_loop.argtypes = [_P, _P, _P, _P, _P, _P, _P, _P, _P, ctypes.c_long, ctypes.c_int,
                               _P, _P, _P]
LIB.tm_closed_loop.restype = ctypes.c_long


def ptr(a: np.ndarray) -> ctypes._Pointer[ctypes.c_double]:
    """Pointer to the data of a C-contiguous float64 array (checked: the kernel trusts it)."""
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise TypeError("kernel arrays must be C-contiguous float64")
    return a.ctypes.data_as(_P)
