"""The closed loop without ROS: plant, estimators and controller, sample by sample.

Two paths give the same numbers: a fused C loop when only the plant's true state or
no state is fed back, and a Python loop that also steps estimators. Both call the same
kernels as the plant and controller nodes do.

The fused loop is the plant kernel's driver ``tm_closed_loop``; it is handed the
controller kernel's step as a C function pointer and its parameter block as an opaque
pointer. This module is the only place that knows both packages: twomass_plant knows no
control law, and twomass_control nothing of the plant.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np

from twomass_control import kernels as control_kernels
from twomass_control.controller import SpeedController
from twomass_estimators.base import Estimator
from twomass_plant.kernels import LIB, ptr
from twomass_plant.plant import Plant, noise_sequence

__all__ = ["LoopResult", "run_loop"]


@dataclass
class LoopResult:
    """Per-sample arrays of one run (rows are samples k = 0..n-1)."""

    w_ref: np.ndarray  # [n]
    meas: np.ndarray  # [n, 3]   w1, w2, me as measured
    state: np.ndarray  # [n, 6]  w1, w2, ms, mSD, me, mL (true)
    command: np.ndarray  # [n, 3] me_ref, w2_fb, ms_fb
    estimates: dict[str, np.ndarray]  # name -> [n, 2] w2, ms
    n: int  # samples completed; < len(w_ref) when the run stopped on a non-finite value
    error: str = ""


def run_loop(plant: Plant, ctrl: SpeedController, w_ref: np.ndarray, mLa: np.ndarray,
             mLp: np.ndarray, *, feedback: str, estimators: list[Estimator]) -> LoopResult:
    """Run the closed loop over the given per-sample reference and load torques."""
    n = w_ref.size
    meas = np.zeros((n, 3))
    state = np.zeros((n, 6))
    cmd = np.zeros((n, 3))
    est = {e.name: np.zeros((n, 2)) for e in estimators}
    if not estimators and feedback in ("true", "none"):
        noise = noise_sequence(plant.params, n)
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (w_ref, mLa, mLp)]
        done = int(LIB.tm_closed_loop(
            ptr(plant.x), ptr(plant._counts), plant._p, ptr(noise),
            control_kernels.STEP_OPAQUE, ctypes.addressof(ctrl.struct), ptr(ctrl.integ),
            *(ptr(a) for a in arrays), n, int(feedback == "true"), ptr(meas), ptr(state),
            ptr(cmd)))
        plant.k += done
        err = ("" if done == n else
               f"controller output is not finite at t = {done * plant.params.Ts:.4f} s")
        return LoopResult(w_ref, meas, state, cmd, est, done, err)
    for e in estimators:
        e.reset()
    fb_index = next((i for i, e in enumerate(estimators) if e.name == feedback), -1)
    for k in range(n):
        m = plant.outputs(mLa[k], mLp[k])
        meas[k] = plant.meas
        state[k] = plant.state
        for e in estimators:
            w2e, mse = e.step(m.w1, m.me)
            if not (math.isfinite(w2e) and math.isfinite(mse)):
                return LoopResult(w_ref, meas, state, cmd, est, k,
                                  f"estimator {e.name!r} returned a non-finite estimate "
                                  f"at t = {k * plant.params.Ts:.4f} s")
            est[e.name][k] = (w2e, mse)
        if feedback == "true":
            w2, ms = plant.state[1], plant.state[2]
        elif fb_index >= 0:
            w2, ms = est[feedback][k]
        else:
            w2 = ms = 0.0
        me_ref = ctrl.step(float(w_ref[k]), m.w1, float(w2), float(ms))
        cmd[k] = (me_ref, w2, ms)
        if not math.isfinite(me_ref):
            return LoopResult(w_ref, meas, state, cmd, est, k,
                              f"controller output is not finite at t = "
                              f"{k * plant.params.Ts:.4f} s")
        plant.advance(me_ref, mLa[k], mLp[k])
    return LoopResult(w_ref, meas, state, cmd, est, n)
