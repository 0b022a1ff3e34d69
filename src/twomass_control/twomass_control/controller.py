"""Discrete PI speed controller with the k1 (shaft torque) and k2 (speed difference) feedbacks.

Structure, verified in docs/control-design.md to place all four closed-loop poles at
(s^2 + 2 xi w0 s + w0^2)^2 for the linear plant::

    me_ref = (KP + KI/s) [w_ref - w1 - k2 (w1 - w2)] - k1 ms

The gains (eqs. 5-8) are computed here; the per-sample law (eq. 9 with the feedbacks and
anti-windup) is the C kernel ``csrc/control_kernels.c``, reading ``ControllerStruct``
(``struct tc_controller``). This package needs nothing of twomass_plant.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import sys
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from twomass_common.config import param, validate
from twomass_common.errors import ConfigError
from twomass_control.kernels import LIB, ptr

__all__ = ["ControllerParams", "ControllerStruct", "Gains", "SpeedController", "check",
           "control_step", "controller_struct", "gains"]

SECTION = "controller"
# Fields that may be +inf: the torque limit (inf: no limit). Every other float is finite.
INF_ALLOWED = frozenset({"me_max"})
# Fields of ControllerParams that the kernel reads after the gains (Tt: the effective one).
KERNEL_PARAMS = ("Ts", "me_max", "Tt")


@dataclass(frozen=True)
class ControllerParams:
    """Design targets and the nominal plant model the gains are computed from."""

    w0: float = param(40.0, "required resonant frequency of the closed loop (eqs. 5-8)",
                      unit="1/s", lo=0.0, lo_open=True)
    xi: float = param(0.7, "required damping coefficient of the closed loop", lo=0.0,
                      lo_open=True)
    T1: float = param(0.203, "nominal motor time constant used for the design", unit="s",
                      lo=0.0, lo_open=True)
    T2: float = param(0.203, "nominal load time constant used for the design", unit="s",
                      lo=0.0, lo_open=True)
    Tc: float = param(0.0026, "nominal stiffness time constant used for the design",
                      unit="s", lo=0.0, lo_open=True)
    Ts: float = param(0.001, "sampling period of the speed loop", unit="s", lo=0.0,
                      lo_open=True)
    me_max: float = param(3.0, "limit of the torque reference (inf: none)", unit="p.u.",
                          lo=0.0, lo_open=True)
    Tt: float = param(0.0, "anti-windup tracking time constant (0: KP/KI)", unit="s",
                      lo=0.0)

    def __post_init__(self) -> None:
        """Refuse a bad value however the parameters are built (override, replace)."""
        check(self)


class Gains(NamedTuple):
    """Controller gains of eqs. 5-8."""

    KP: float
    KI: float
    k1: float
    k2: float


def gains(c: ControllerParams, *, feedbacks: bool = True) -> Gains:
    """Gains from w0, xi, T1, T2, Tc (eqs. 5-8); ``feedbacks=False`` is the classical PI."""
    KI = c.w0**4 * c.T1 * c.T2 * c.Tc  # eq. 5
    KP = 4.0 * c.xi * c.w0**3 * c.T1 * c.T2 * c.Tc  # eq. 6
    if not feedbacks:
        return Gains(KP, KI, 0.0, 0.0)
    k2 = 1.0 / (c.w0**2 * c.T2 * c.Tc) - 1.0  # eq. 7
    k1 = c.T1 / c.T2 * (4.0 * c.xi**2 - k2) / (1.0 + k2) - 1.0  # eq. 8
    return Gains(KP, KI, k1, k2)


class ControllerStruct(ctypes.Structure):
    """``struct tc_controller`` of ``csrc/control_kernels.h``: Gains, then KERNEL_PARAMS."""

    _fields_ = [(name, ctypes.c_double) for name in (*Gains._fields, *KERNEL_PARAMS)]


_S = ctypes.POINTER(ControllerStruct)
if LIB.tc_controller_size() != ctypes.sizeof(ControllerStruct):
    raise ImportError(f"the controller kernel's struct tc_controller has "
                      f"{LIB.tc_controller_size()} bytes, ControllerStruct "
                      f"{ctypes.sizeof(ControllerStruct)}: rebuild it with "
                      "'pip install -e src/twomass_control'")
LIB.tc_control_step.argtypes = [_S, ctypes.POINTER(ctypes.c_double), ctypes.c_double,
                                ctypes.c_double, ctypes.c_double, ctypes.c_double]
LIB.tc_control_step.restype = ctypes.c_double


def _tracking_time(c: ControllerParams, g: Gains) -> float:
    return c.Tt if c.Tt > 0.0 else g.KP / g.KI


def controller_struct(c: ControllerParams, g: Gains) -> ControllerStruct:
    """The kernel's parameter block: the gains, Ts, me_max and the effective Tt."""
    return ControllerStruct(g.KP, g.KI, g.k1, g.k2, c.Ts, c.me_max, _tracking_time(c, g))


def check(c: ControllerParams, section: str = SECTION) -> None:
    """Refuse what single ranges miss: inf, and design targets whose gains are not finite.

    The declared ranges and NaN come first (``validate``); each problem is one
    ConfigError line naming the parameters and what is expected.
    """
    validate(c, section)
    for f in dataclasses.fields(c):
        v = getattr(c, f.name)
        if not math.isfinite(v) and f.name not in INF_ALLOWED:
            unit = f" {f.metadata['unit']}" if f.metadata.get("unit") else ""
            raise ConfigError(f"parameter '{section}.{f.name}' = {v}{unit}: expected a "
                              "finite number")
    if c.Tt > 0.0 and not math.isfinite(1.0 / c.Tt):
        raise ConfigError(f"parameter '{section}.Tt' = {c.Tt} s: expected 0 or >= "
                          f"{sys.float_info.min} s (its reciprocal overflows)")
    design = ", ".join(f"'{section}.{n}' = {getattr(c, n)}" for n in ("w0", "xi", "T1", "T2",
                                                                        "Tc"))
    try:
        g = gains(c)
    except (OverflowError, ZeroDivisionError):
        raise ConfigError(f"parameters {design}: the gains of eqs. 5-8 overflow; expected "
                          "design targets that give finite gains") from None
    bad = [f"{k} = {v}" for k, v in g._asdict().items() if not math.isfinite(v)]
    if not bad and not (g.KP > 0.0 and g.KI > 0.0):  # underflowed: no integral action
        bad = [f"KP = {g.KP}", f"KI = {g.KI}"]
    if not bad and not math.isfinite(_tracking_time(c, g)):
        bad = [f"Tt = KP/KI = {_tracking_time(c, g)}"]
    if bad:
        raise ConfigError(f"parameters {design}: the gains of eqs. 5-8 give "
                          f"{', '.join(bad)}; expected finite gains with KP, KI > 0")


def control_step(c: ControllerStruct, integ: np.ndarray, w_ref: float, w1: float, w2: float,
                 ms: float) -> float:
    """One sample of the controller; ``integ[0]`` is the PI integrator, updated in place.

    The C kernel computes, with e = w_ref - w1 - k2 (w1 - w2) (the k2 feedback at the
    PI input) and u = KP e + x_I - k1 ms (eq. 9 minus the k1 feedback): me_ref = u limited
    to +-me_max, and x_I += Ts (KI e + (me_ref - u) / Tt), the back-calculation
    anti-windup that makes the integrator track the limited output.
    """
    return float(LIB.tc_control_step(c, ptr(integ), w_ref, w1, w2, ms))


class SpeedController:
    """The speed controller as used by the controller node and the offline simulator."""

    def __init__(self, params: ControllerParams, *, feedbacks: bool = True) -> None:
        """Compute the gains; ``feedbacks=False`` gives the classical PI (k1 = k2 = 0)."""
        self.params = params
        self.gains = gains(params, feedbacks=feedbacks)
        self.struct = controller_struct(params, self.gains)
        self._integ = np.zeros(1)
        # Taken once: the per-sample path is one C call.
        self._ptrs = (ctypes.pointer(self.struct), ptr(self._integ))

    @property
    def integ(self) -> np.ndarray:
        """The PI integrator x_I, as a one-element array the kernel updates in place."""
        return self._integ

    @integ.setter
    def integ(self, value: np.ndarray) -> None:
        # Copied, not rebound: the kernel keeps the pointer to this controller's array, so
        # a controller rebuilt with new gains carries the old integrator on.
        self._integ[:] = value

    def step(self, w_ref: float, w1: float, w2: float, ms: float) -> float:
        """Return me_ref for this sample from the reference, w1 and the fed-back w2, ms."""
        return float(LIB.tc_control_step(self._ptrs[0], self._ptrs[1], w_ref, w1, w2, ms))
