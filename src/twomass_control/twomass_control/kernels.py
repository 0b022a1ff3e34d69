"""The compiled C kernel of the speed controller (``csrc/control_kernels.c``), via ctypes.

Built by ``pip install`` of this package (``setup.py``); a plain shared library like the
plant's, and independent of it. ``STEP_OPAQUE`` is the address of the step with the
signature of the plant's ``tm_control_fn``, for the offline simulator's fused loop.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
from pathlib import Path

import numpy as np

__all__ = ["LIB", "STEP_OPAQUE", "ptr"]

_D = ctypes.c_double
_P = ctypes.POINTER(ctypes.c_double)


def _load() -> ctypes.CDLL:
    here = Path(__file__).parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        lib = here / f"_kernels{suffix}"
        if lib.exists():
            return ctypes.CDLL(str(lib))
    raise ImportError(f"the twomass controller kernel is not built in {here}: run 'make "
                      "venv' (or 'pip install -e src/twomass_control') to build it")


LIB = _load()
LIB.tc_controller_size.argtypes = []
LIB.tc_controller_size.restype = ctypes.c_size_t
# tc_control_step's first argument is typed by controller.py, which defines the struct.
LIB.tc_control_step_opaque.argtypes = [ctypes.c_void_p, _P, _D, _D, _D, _D]
LIB.tc_control_step_opaque.restype = _D
STEP_OPAQUE = ctypes.cast(LIB.tc_control_step_opaque, ctypes.c_void_p)


def ptr(a: np.ndarray) -> ctypes._Pointer[ctypes.c_double]:
    """Pointer to the data of a C-contiguous float64 array (checked: the kernel trusts it)."""
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise TypeError("kernel arrays must be C-contiguous float64")
    return a.ctypes.data_as(_P)
