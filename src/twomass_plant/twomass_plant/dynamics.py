"""Two-mass dynamics f(t, x, u, p) and its sampled integration (C kernel, see kernels.py).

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

``p`` is the kernel's parameter block ``kernels.plant_struct(params)``
(``struct tm_plant_params``, named fields). The equations themselves are in
``csrc/plant_kernels.c``, with the paper's equation numbers over the lines that implement
them; the layouts are in ``csrc/plant_kernels.h``.
"""

from __future__ import annotations

import numpy as np

from twomass_plant.kernels import LIB, PlantStruct, ptr

__all__ = ["advance", "encoder_count", "f", "load_torque", "outputs", "shaft_torque"]

# The order of enum tm_state in csrc/plant_kernels.h (a test compares the two).
X_W1, X_W2, X_MSD, X_ME, X_TH1, X_TH2 = range(6)
N_STATE = 6
# Columns of the outputs, as published on /twomass/state and /twomass/measurement.
STATE_NAMES = ("w1", "w2", "ms", "mSD", "me", "mL")
MEAS_NAMES = ("w1", "w2", "me")


def shaft_torque(mSD: float, eps: float) -> float:
    """Dead zone of eq. 4: ms = mSD - eps/2 sgn(mSD) outside the gap, 0 inside."""
    return float(LIB.tm_shaft_torque(mSD, eps))


def load_torque(w2: float, mL_active: float, mL_passive: float, w_stick: float) -> float:
    """Torque of the load machine: active part plus a passive part opposing w2 [p.u.]."""
    return float(LIB.tm_load_torque(w2, mL_active, mL_passive, w_stick))


def encoder_count(theta: float, ppr: float) -> float:
    """Integer count of an incremental encoder at shaft angle ``theta`` [rad]."""
    return float(LIB.tm_encoder_count(theta, ppr))


def f(t: float, x: np.ndarray, u: np.ndarray, p: PlantStruct) -> np.ndarray:
    """Time derivative dx/dt of the plant (eqs. 1-4); ``u[0]`` is limited to me_max."""
    dx = np.empty(N_STATE)
    LIB.tm_f(t, ptr(np.ascontiguousarray(x, dtype=float)),
             ptr(np.ascontiguousarray(u, dtype=float)), p, ptr(dx))
    return dx


def advance(x: np.ndarray, me_ref: float, mL_active: float, mL_passive: float,
            p: PlantStruct) -> None:
    """Integrate ``x`` in place over one sampling period with RK4 substeps (ZOH input)."""
    LIB.tm_advance(ptr(x), me_ref, mL_active, mL_passive, p)


def outputs(x: np.ndarray, counts: np.ndarray, mL_active: float, mL_passive: float,
            me_noise: float, p: PlantStruct, meas: np.ndarray, state: np.ndarray) -> None:
    """Sample the sensors and the true state at the current instant t_k.

    ``counts`` holds the encoder counts of the previous sample and is updated in place.
    ``meas`` receives [w1, w2, me] as measured; ``state`` the true
    [w1, w2, ms, mSD, me, mL]. ``me_noise`` is this sample's torque noise [p.u.].
    """
    LIB.tm_outputs(ptr(x), ptr(counts), mL_active, mL_passive, me_noise, p, ptr(meas),
                   ptr(state))
