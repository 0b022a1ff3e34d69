"""The model side of identification: the project's plant kernel driven by the measured torque.

The plant of eqs. 1-4 is simulated with ``twomass_plant``'s kernel (``tm_advance``), the
measured motor torque me as its input (the torque loop is bypassed, Tm = 0, so the
model's torque is the measured one) and ideal sensors; the outputs are w1 and w2.
"""

from __future__ import annotations

import ctypes
import dataclasses

import numpy as np

from twomass_plant.kernels import LIB, plant_struct, ptr
from twomass_plant.params import PlantParams

__all__ = ["simulate", "with_values"]

# RK4 substeps per sample for the model: the resonance of drives identified here stays
# far below 1/(Ts/2), and fewer substeps keep an output-error fit within seconds.
SUBSTEPS = 3


def with_values(base: PlantParams, values: dict[str, float]) -> PlantParams:
    """``base`` with ``values`` replaced; ideal sensors, no torque loop, no limit."""
    fixed = {"ppr": 0, "me_noise": 0.0, "Tm": 0.0, "me_max": float("inf"),
             "substeps": SUBSTEPS}
    return dataclasses.replace(base, **{**values, **fixed})  # type: ignore[arg-type]


def simulate(p: PlantParams, me: np.ndarray, mL: np.ndarray, w1_0: float, w2_0: float,
             mSD_0: float) -> np.ndarray:
    """Model speeds w1, w2 and twist [n, 3] for the input torque ``me`` (held over each period).

    As encoders report them: sample k is the mean speed over the period before t_k,
    the angle difference over Ts (sample 0: the initial speeds); the twist is the angle
    between the shafts since sample 0 over w_N [p.u. s].
    """
    n = me.size
    x = np.array([w1_0, w2_0, mSD_0, 0.0, 0.0, 0.0])
    xp = ptr(x)
    ps = ctypes.pointer(plant_struct(p))
    th = np.empty((n, 2))
    adv = LIB.tm_advance
    for k, (u, load) in enumerate(zip(me.tolist(), mL.tolist(), strict=True)):
        th[k, 0] = x[4]
        th[k, 1] = x[5]
        adv(xp, u, load, 0.0, ps)
    out = np.empty((n, 3))
    out[0, :2] = (w1_0, w2_0)
    out[1:, :2] = np.diff(th, axis=0) / (p.Ts * p.w_N)
    out[:, 2] = (th[:, 0] - th[:, 1]) / p.w_N
    return out
