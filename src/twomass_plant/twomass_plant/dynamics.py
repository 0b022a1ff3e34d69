"""Two-mass dynamics f(t, x, u, p) and its sampled integration, JIT-compiled.

State order, used by the plant, the offline simulator and the observers' models::

    x = [w1, w2, mSD, me, th1, th2]
        w1, w2  motor and load speed                       # p.u.
        mSD     shaft torque before the backlash (eq. 3)   # p.u.
        me      motor torque after the torque loop         # p.u.
        th1,th2 shaft angles seen by the encoders          # rad

Input order::

    u = [me_ref, mL_active, mL_passive]
        me_ref      torque reference from the speed controller            # p.u.
        mL_active   load torque that acts whatever the speed              # p.u.
        mL_passive  load torque that opposes the load speed (Fig. 10)     # p.u.

``p`` is ``PlantParams.packed()``; the indices ``P_*`` name its entries.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["advance", "f", "outputs", "shaft_torque"]

P_T1, P_T2, P_TC, P_EPS, P_F1C, P_F1V, P_F2C, P_F2V, P_WS, P_TM, P_MEMAX, P_TS, P_NSUB, \
    P_PPR, P_WN = range(15)
X_W1, X_W2, X_MSD, X_ME, X_TH1, X_TH2 = range(6)
N_STATE = 6
# Columns of the true-state output row, as published on /twomass/state.
STATE_NAMES = ("w1", "w2", "ms", "mSD", "me", "mL")
MEAS_NAMES = ("w1", "w2", "me")
TWO_PI = 2.0 * math.pi


@njit(cache=True)
def shaft_torque(mSD: float, eps: float) -> float:
    """Dead zone of eq. 4: ms = mSD - eps/2 sgn(mSD) outside the gap, 0 inside."""
    half = 0.5 * eps
    if mSD > half:
        return mSD - half
    if mSD < -half:
        return mSD + half
    return 0.0


@njit(cache=True)
def _smooth_sign(w: float, w_stick: float) -> float:
    # tanh instead of sgn keeps friction well posed at w = 0: no chattering at reversals.
    return math.tanh(w / w_stick)


@njit(cache=True)
def load_torque(w2: float, mL_active: float, mL_passive: float, w_stick: float) -> float:
    """Torque of the load machine: active part plus a passive part opposing w2 [p.u.]."""
    return mL_active + mL_passive * _smooth_sign(w2, w_stick)


@njit(cache=True)
def _rhs(w1: float, w2: float, mSD: float, me: float, me_cmd: float, mLa: float,
         mLp: float, p: np.ndarray) -> tuple[float, float, float, float, float, float]:
    ws = p[P_WS]
    ms = shaft_torque(mSD, p[P_EPS])
    mf1 = p[P_F1C] * _smooth_sign(w1, ws) + p[P_F1V] * w1
    mf2 = p[P_F2C] * _smooth_sign(w2, ws) + p[P_F2V] * w2
    mL = load_torque(w2, mLa, mLp, ws)
    dw1 = (me - ms - mf1) / p[P_T1]  # eq. 1
    dw2 = (ms - mL - mf2) / p[P_T2]  # eq. 2
    dmSD = (w1 - w2) / p[P_TC]  # eq. 3
    tm = p[P_TM]
    dme = (me_cmd - me) / tm if tm > 0.0 else 0.0  # first-order torque loop
    return dw1, dw2, dmSD, dme, w1 * p[P_WN], w2 * p[P_WN]


@njit(cache=True)
def f(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Time derivative dx/dt of the two-mass plant (eqs. 1-4), ``me_ref`` already limited."""
    me_cmd = min(max(u[0], -p[P_MEMAX]), p[P_MEMAX])
    d = _rhs(x[0], x[1], x[2], x[3], me_cmd, u[1], u[2], p)
    out = np.empty(N_STATE)
    for i in range(N_STATE):
        out[i] = d[i]
    return out


@njit(cache=True)
def advance(x: np.ndarray, me_ref: float, mL_active: float, mL_passive: float,
            p: np.ndarray) -> None:
    """Integrate ``x`` in place over one sampling period with RK4 substeps (ZOH input)."""
    me_cmd = min(max(me_ref, -p[P_MEMAX]), p[P_MEMAX])  # converter current limit
    if p[P_TM] <= 0.0:
        x[X_ME] = me_cmd  # ideal torque loop: me follows me_ref at once
    n = int(p[P_NSUB])
    h = p[P_TS] / n
    a0, a1, a2, a3, a4, a5 = x[0], x[1], x[2], x[3], x[4], x[5]
    for _ in range(n):
        k1 = _rhs(a0, a1, a2, a3, me_cmd, mL_active, mL_passive, p)
        k2 = _rhs(a0 + 0.5 * h * k1[0], a1 + 0.5 * h * k1[1], a2 + 0.5 * h * k1[2],
                  a3 + 0.5 * h * k1[3], me_cmd, mL_active, mL_passive, p)
        k3 = _rhs(a0 + 0.5 * h * k2[0], a1 + 0.5 * h * k2[1], a2 + 0.5 * h * k2[2],
                  a3 + 0.5 * h * k2[3], me_cmd, mL_active, mL_passive, p)
        k4 = _rhs(a0 + h * k3[0], a1 + h * k3[1], a2 + h * k3[2], a3 + h * k3[3],
                  me_cmd, mL_active, mL_passive, p)
        c = h / 6.0
        a0 += c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        a1 += c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        a2 += c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        a3 += c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        a4 += c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
        a5 += c * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
    x[0], x[1], x[2], x[3], x[4], x[5] = a0, a1, a2, a3, a4, a5


@njit(cache=True)
def encoder_count(theta: float, ppr: float) -> float:
    """Integer count of an incremental encoder at shaft angle ``theta`` [rad]."""
    return math.floor(theta * ppr / TWO_PI)


@njit(cache=True)
def outputs(x: np.ndarray, counts: np.ndarray, mL_active: float, mL_passive: float,
            me_noise: float, p: np.ndarray, meas: np.ndarray, state: np.ndarray) -> None:
    """Sample the sensors and the true state at the current instant t_k.

    ``counts`` holds the encoder counts of the previous sample and is updated in place.
    ``meas`` receives [w1, w2, me] as measured; ``state`` the true
    [w1, w2, ms, mSD, me, mL]. ``me_noise`` is this sample's torque noise [p.u.].
    """
    ppr = p[P_PPR]
    if ppr > 0.0:
        # Speed from the count difference over one sample: quantised to one count / Ts.
        scale = TWO_PI / ppr / p[P_TS] / p[P_WN]
        n1 = encoder_count(x[X_TH1], ppr)
        n2 = encoder_count(x[X_TH2], ppr)
        meas[0] = (n1 - counts[0]) * scale
        meas[1] = (n2 - counts[1]) * scale
        counts[0] = n1
        counts[1] = n2
    else:
        meas[0] = x[X_W1]
        meas[1] = x[X_W2]
    meas[2] = x[X_ME] + me_noise
    state[0] = x[X_W1]
    state[1] = x[X_W2]
    state[2] = shaft_torque(x[X_MSD], p[P_EPS])
    state[3] = x[X_MSD]
    state[4] = x[X_ME]
    state[5] = load_torque(x[X_W2], mL_active, mL_passive, p[P_WS])
