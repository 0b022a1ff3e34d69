"""Discrete PI speed controller with the k1 (shaft torque) and k2 (speed difference) feedbacks.

Structure, verified in docs/control-design.md to place all four closed-loop poles at
(s^2 + 2 xi w0 s + w0^2)^2 for the linear plant::

    me_ref = (KP + KI/s) [w_ref - w1 - k2 (w1 - w2)] - k1 ms
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from twomass_common.config import param
from twomass_plant.kernels import LIB, ptr

__all__ = ["ControllerParams", "Gains", "SpeedController", "control_step", "gains"]

G_KP, G_KI, G_K1, G_K2, G_TS, G_MEMAX, G_TT = range(7)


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
    me_max: float = param(3.0, "limit of the torque reference", unit="p.u.", lo=0.0,
                          lo_open=True)
    Tt: float = param(0.0, "anti-windup tracking time constant (0: KP/KI)", unit="s",
                      lo=0.0)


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


def packed(c: ControllerParams, g: Gains) -> np.ndarray:
    """Return the float vector ``control_step`` reads (indices ``G_*``)."""
    tt = c.Tt if c.Tt > 0.0 else g.KP / g.KI
    return np.array([g.KP, g.KI, g.k1, g.k2, c.Ts, c.me_max, tt], dtype=np.float64)


def control_step(g: np.ndarray, integ: np.ndarray, w_ref: float, w1: float, w2: float,
                 ms: float) -> float:
    """One sample of the controller; ``integ[0]`` is the PI integrator, updated in place.

    The C kernel computes, with e = w_ref - w1 - k2 (w1 - w2) (the k2 feedback at the
    PI input) and u = KP e + x_I - k1 ms (eq. 9 minus the k1 feedback): me_ref = u limited
    to +-me_max, and x_I += Ts (KI e + (me_ref - u) / Tt), the back-calculation
    anti-windup that makes the integrator track the limited output.
    """
    return float(LIB.tm_control_step(ptr(g), ptr(integ), w_ref, w1, w2, ms))


class SpeedController:
    """The speed controller as used by the controller node and the offline simulator."""

    def __init__(self, params: ControllerParams, *, feedbacks: bool = True) -> None:
        """Compute the gains; ``feedbacks=False`` gives the classical PI (k1 = k2 = 0)."""
        self.params = params
        self.gains = gains(params, feedbacks=feedbacks)
        self.packed = packed(params, self.gains)
        self.integ = np.zeros(1)
        self._ptrs = (ptr(self.packed), ptr(self.integ))

    def step(self, w_ref: float, w1: float, w2: float, ms: float) -> float:
        """Return me_ref for this sample from the reference, w1 and the fed-back w2, ms."""
        return float(LIB.tm_control_step(self._ptrs[0], self._ptrs[1], w_ref, w1, w2, ms))
