"""A first estimate from the plant's equations with the measured signals (equation error).

With both encoders the shaft's twist is the integral of w1 - w2 (the count difference),
so eq. 3 gives mSD = mSD_0 + twist / Tc and eqs. 1-2 become

    T1 dw1/dt = me - ms - mf1(w1),   T2 dw2/dt = ms - mL - mf2(w2),   ms = dz(mSD, eps),

linear in T1, T2, 1/Tc, mSD_0 and the four friction coefficients once eps = 0. Every
signal passes the same zero-phase low-pass filter first (the equations hold for the
filtered signals too, so the filter adds no bias), the derivatives are central
differences of the filtered speeds. A linear least-squares solve gives the start, a
nonlinear one (scipy.optimize.least_squares) adds the backlash eps.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize, signal

from twomass_sim.identify.data import IdentData

__all__ = ["CUTOFF_HZ", "equation_error", "smooth"]

CUTOFF_HZ = 40.0  # low-pass of the equation-error fit: above the resonances met here


def smooth(x: np.ndarray, Ts: float, cutoff: float = CUTOFF_HZ) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass (filtfilt)."""
    sos = signal.butter(2, min(cutoff * 2 * Ts, 0.9), output="sos")
    return signal.sosfiltfilt(sos, x)


def _dz(m: np.ndarray, eps: float) -> np.ndarray:
    """Dead zone of eq. 4."""
    half = 0.5 * eps
    return np.where(m > half, m - half, np.where(m < -half, m + half, 0.0))


def equation_error(d: IdentData, w_stick: float) -> dict[str, float]:
    """First estimates of T1, T2, Tc, eps, mf*_c, mf*_v and mSD_0 (needs w2)."""
    assert d.w2 is not None
    Ts = d.Ts
    twist = np.cumsum(d.w1 - d.w2) * Ts  # p.u. s: mSD = mSD_0 + twist / Tc (eq. 3)
    F = lambda x: smooth(x, Ts)  # noqa: E731
    w1f, w2f = F(d.w1), F(d.w2)
    dw1, dw2 = np.gradient(w1f, Ts), np.gradient(w2f, Ts)
    me, mL, tw = F(d.me), F(d.mL), F(twist)
    s1, s2 = F(np.tanh(d.w1 / w_stick)), F(np.tanh(d.w2 / w_stick))
    v1, v2 = w1f, w2f
    edge = int(round(0.1 / Ts))  # filter transients at both ends
    sl = slice(edge, d.n - edge)
    z = np.zeros(d.n)
    one = np.ones(d.n)
    # Unknowns: T1, T2, k = 1/Tc, mSD_0, mf1_c, mf1_v, mf2_c, mf2_v
    A1 = np.column_stack([dw1, z, tw, one, s1, v1, z, z])  # = me
    A2 = np.column_stack([z, dw2, -tw, -one, z, z, s2, v2])  # = -mL
    A = np.vstack([A1[sl], A2[sl]])
    b = np.concatenate([me[sl], -mL[sl]])
    theta, *_ = np.linalg.lstsq(A, b, rcond=None)
    T1, T2, k, m0 = theta[:4]
    fr = np.maximum(theta[4:], 0.0)

    def residual(q: np.ndarray) -> np.ndarray:
        T1_, T2_, k_, m0_, eps_, a, b_, c, e = q
        ms = F(_dz(m0_ + k_ * twist, eps_))
        r1 = T1_ * dw1 + ms + a * s1 + b_ * v1 - me
        r2 = T2_ * dw2 - ms + c * s2 + e * v2 + mL
        return np.concatenate([r1[sl], r2[sl]])

    q0 = np.array([max(T1, 1e-3), max(T2, 1e-3), max(k, 1.0), m0, 0.005, *fr])
    lo = [1e-4, 1e-4, 1e-2, -np.inf, 0.0, 0.0, 0.0, 0.0, 0.0]
    hi = [np.inf, np.inf, np.inf, np.inf, 0.5, 1.0, 5.0, 1.0, 5.0]
    sol = optimize.least_squares(residual, np.clip(q0, lo, hi), bounds=(lo, hi),
                                 x_scale=np.maximum(np.abs(q0), 1e-3), max_nfev=60)
    T1, T2, k, m0, eps, a, b_, c, e = sol.x
    # mSD_0 as the fit of the output-error model will use it: the value at sample 0.
    return {"T1": T1, "T2": T2, "Tc": 1.0 / k, "eps": eps, "mf1_c": a, "mf1_v": b_,
            "mf2_c": c, "mf2_v": e, "mSD_0": m0}
