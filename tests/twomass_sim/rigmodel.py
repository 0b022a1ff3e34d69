"""A rig model that is not the project's kernel: test data for identification.

scipy's adaptive integrator (Dormand-Prince 5(4), ``scipy.integrate.ode``'s dopri5,
continued across sampling periods with the held input changed); Stribeck
friction with its own smoothing; a converter with one sample of dead time and a
first-order current loop; a PI speed controller of its own with a clamp; encoders of
36000 ppr on both shafts; noise on the measured torque. Speeds in per unit of w_N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import ode

from twomass_common.scenarios import ident_profile

__all__ = ["PLANTS", "RigPlant", "record", "write_csv"]


@dataclass(frozen=True)
class RigPlant:
    """Constants of one test rig (p.u., s)."""

    name: str
    T1: float
    T2: float
    Tc: float
    eps: float
    Fc1: float  # Coulomb friction (the level a Coulomb + viscous model should find)
    Fv1: float
    Fc2: float
    Fv2: float
    stribeck: float = 1.4  # static friction Fs = stribeck * Fc
    vs: float = 0.01  # Stribeck speed
    Tm: float = 0.0004  # current loop
    delay: int = 1  # converter dead time [samples]
    noise: float = 0.003  # measured torque noise std
    ppr: int = 36000
    w_N: float = 1500 * math.pi / 30

    @property
    def resonance(self) -> float:
        """Resonance angular frequency of the linear plant [1/s]."""
        return math.sqrt((self.T1 + self.T2) / (self.T1 * self.T2 * self.Tc))


PLANTS = (
    RigPlant("light_load", T1=0.25, T2=0.12, Tc=0.0015, eps=0.015, Fc1=0.015, Fv1=0.008,
             Fc2=0.01, Fv2=0.006),
    RigPlant("heavy_load", T1=0.15, T2=0.45, Tc=0.004, eps=0.03, Fc1=0.025, Fv1=0.012,
             Fc2=0.03, Fv2=0.015),
    RigPlant("stiff", T1=0.3, T2=0.3, Tc=0.0008, eps=0.01, Fc1=0.02, Fv1=0.005,
             Fc2=0.015, Fv2=0.01),
)


def _friction(w: float, Fc: float, Fv: float, p: RigPlant) -> float:
    level = Fc * (1 + (p.stribeck - 1) * math.exp(-(w / p.vs) ** 2))
    return level * math.tanh(w / 5e-4) + Fv * w


def _rhs(_t: float, x: np.ndarray, u: float, mL: float, p: RigPlant) -> list[float]:
    w1, w2, mSD, me = x[0], x[1], x[2], x[3]
    half = 0.5 * p.eps
    ms = mSD - half if mSD > half else (mSD + half if mSD < -half else 0.0)
    return [(me - ms - _friction(w1, p.Fc1, p.Fv1, p)) / p.T1,
            (ms - mL - _friction(w2, p.Fc2, p.Fv2, p)) / p.T2,
            (w1 - w2) / p.Tc, (u - me) / p.Tm, w1 * p.w_N, w2 * p.w_N]


def record(p: RigPlant, seconds: float, *, seed: int = 5, Ts: float = 1e-3,
           load: float = 0.0) -> dict[str, np.ndarray]:
    """A closed-loop run of the ident profile (seed picks the PRBS and levels) on ``p``."""
    scen = ident_profile(seed=seed, duration=seconds)
    n = int(round(seconds / Ts))
    t = np.arange(n) * Ts
    w_ref = scen.w_ref.at(t)
    if seed != 5:  # an unseen profile: other levels too
        w_ref = w_ref * 0.8 + 0.05 * np.sin(2 * np.pi * 0.37 * t)
    T = p.T1 + p.T2
    wc = 20.0
    kp, ki = 1.6 * wc * T, wc * wc * T
    rng = np.random.default_rng(seed + 100)
    x = np.zeros(6)
    solver = ode(_rhs).set_integrator("dopri5", rtol=1e-6, atol=1e-9, nsteps=10000)
    solver.set_initial_value(x, 0.0)
    counts = np.zeros(2)
    integ = 0.0
    queue = [0.0] * p.delay
    out = {k: np.empty(n) for k in ("w1", "w2", "me", "me_ref")}
    step = 2 * math.pi / p.ppr / Ts / p.w_N
    mL = np.full(n, load)
    for k in range(n):
        c = np.floor(x[4:6] * p.ppr / (2 * math.pi))
        w1m, w2m = (c - counts) * step
        counts = c
        e = w_ref[k] - w1m
        u = kp * e + integ
        if abs(u) < 2.5:
            integ += ki * e * Ts
        u = max(-2.5, min(2.5, u))
        out["w1"][k], out["w2"][k] = w1m, w2m
        out["me"][k] = x[3] + p.noise * rng.standard_normal()
        out["me_ref"][k] = u
        queue.append(u)
        applied = queue.pop(0)
        solver.set_f_params(applied, float(mL[k]), p)
        x = solver.integrate((k + 1) * Ts)
    return {"t": t, **out, "mL": mL}


def write_csv(path: str, rec: dict[str, np.ndarray], p: RigPlant) -> None:
    """Write a record as a lab would: speeds in rpm, torque in p.u., a header row."""
    rpm = p.w_N * 30 / math.pi
    cols = {"t": rec["t"], "n_mot": rec["w1"] * rpm, "n_load": rec["w2"] * rpm,
            "m_mot": rec["me"], "m_ref": rec["me_ref"]}
    names = list(cols)
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for i in range(rec["t"].size):
            fh.write(",".join(f"{cols[c][i]:.9g}" for c in names) + "\n")
