"""Frequency responses: measured (Welch cross spectra) and the linear model's (eqs. 1-3)."""

from __future__ import annotations

import numpy as np
from scipy import signal

from twomass_plant.params import PlantParams

__all__ = ["measured_response", "model_response", "peaks"]


def measured_response(u: np.ndarray, y: np.ndarray, Ts: float, seg_s: float = 1.0
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H1 estimate Pyu / Puu of y over u: frequency [Hz], response, coherence."""
    nper = min(u.size, int(round(seg_s / Ts)))
    f, Puu = signal.welch(u - u.mean(), fs=1 / Ts, nperseg=nper)
    _, Puy = signal.csd(u - u.mean(), y - y.mean(), fs=1 / Ts, nperseg=nper)
    _, coh = signal.coherence(u, y, fs=1 / Ts, nperseg=nper)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Puy / Puu
    return f, H, coh


def model_response(p: PlantParams, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """me -> w1 and me -> w2 of the linear plant (eqs. 1-3, viscous friction), as measured."""
    s = 2j * np.pi * np.where(f > 0, f, 1e-9)
    k = 1.0 / (p.Tc * s)
    a11 = p.T1 * s + p.mf1_v + k
    a22 = p.T2 * s + p.mf2_v + k
    det = a11 * a22 - k * k
    # The encoders' speed is the mean over one period: a sinc-like lag.
    enc = (1 - np.exp(-s * p.Ts)) / (s * p.Ts)
    return a22 / det * enc, k / det * enc


def peaks(f: np.ndarray, H1: np.ndarray, band: tuple[float, float]
          ) -> tuple[float, float]:
    """Anti-resonance and resonance [Hz] of me -> w1: minimum and maximum of |H1| f."""
    sel = (f >= band[0]) & (f <= band[1]) & np.isfinite(H1)
    if sel.sum() < 3:
        return float("nan"), float("nan")
    g = np.abs(H1[sel]) * f[sel]
    fs = f[sel]
    i_max = int(np.argmax(g))
    i_min = int(np.argmin(g[:i_max])) if i_max > 0 else 0
    return float(fs[i_min]), float(fs[i_max])
