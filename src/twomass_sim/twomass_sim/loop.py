"""The closed loop without ROS: plant, estimators and controller, sample by sample.

Two paths give the same numbers: a fused C loop when only the plant's true state or
no state is fed back, and a Python loop that also steps estimators. Both call the same
kernels as the plant and controller nodes do.

Dropped samples (``drops``) are what a real-time run shows when the plant or the graph
is late: the plant keeps running, but neither the estimators nor the controller see
those samples; the controller holds its last command over them, and each estimator
is told of the gap before its next sample (``base.Stepper``). A not-valid estimate is
not fed back: the last valid one is held, as the controller node's switch does.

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
from twomass_estimators.base import Estimator, Stepper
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
    # Samples the estimators and controller saw ([n] bool); None: every one.
    delivered: np.ndarray | None = None
    # Per estimator, whether each sample's estimate was valid ([n] bool); None: all.
    valid: dict[str, np.ndarray] | None = None


def run_loop(plant: Plant, ctrl: SpeedController, w_ref: np.ndarray, mLa: np.ndarray,
             mLp: np.ndarray, *, feedback: str, estimators: list[Estimator],
             drops: np.ndarray | None = None) -> LoopResult:
    """Run the closed loop over the given per-sample reference and load torques.

    ``drops`` [n] bool marks the samples no estimator and no controller sees.
    """
    n = w_ref.size
    if drops is not None and not drops[:n].any():
        drops = None
    if drops is not None:
        return _run_dropping(plant, ctrl, w_ref, mLa, mLp, feedback, estimators,
                             np.asarray(drops[:n], dtype=bool))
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


def _run_dropping(plant: Plant, ctrl: SpeedController, w_ref: np.ndarray, mLa: np.ndarray,
                  mLp: np.ndarray, feedback: str, estimators: list[Estimator],
                  drops: np.ndarray) -> LoopResult:
    """The Python loop with samples dropped: the plant runs on, the rest waits them out."""
    n = w_ref.size
    meas = np.zeros((n, 3))
    state = np.zeros((n, 6))
    cmd = np.zeros((n, 3))
    est = {e.name: np.zeros((n, 2)) for e in estimators}
    valid = {e.name: np.ones(n, dtype=bool) for e in estimators}
    delivered = ~drops
    steppers = [Stepper(e) for e in estimators]
    for s in steppers:
        s.reset()
    fb_index = next((i for i, e in enumerate(estimators) if e.name == feedback), -1)
    held = np.zeros(3)  # the last command: held over dropped samples
    fed = (0.0, 0.0)  # the last valid feedback
    missed = 0
    Ts = plant.params.Ts
    for k in range(n):
        m = plant.outputs(mLa[k], mLp[k])
        meas[k] = plant.meas
        state[k] = plant.state
        if drops[k]:
            missed += 1
            cmd[k] = held
            for e in estimators:
                est[e.name][k] = est[e.name][k - 1] if k else 0.0
                valid[e.name][k] = False
            plant.advance(float(held[0]), mLa[k], mLp[k])
            continue
        for s in steppers:
            w2e, mse, ok = s.step(m.w1, m.me, missed)
            name = s.est.name
            if not (math.isfinite(w2e) and math.isfinite(mse)):
                return LoopResult(w_ref, meas, state, cmd, est, k,
                                  f"estimator {name!r} returned a non-finite estimate "
                                  f"at t = {k * Ts:.4f} s", delivered[:k], valid)
            est[name][k] = (w2e, mse)
            valid[name][k] = ok
        missed = 0
        if feedback == "true":
            fed = (float(plant.state[1]), float(plant.state[2]))
        elif fb_index >= 0:
            if valid[feedback][k]:
                fed = (float(est[feedback][k, 0]), float(est[feedback][k, 1]))
        else:
            fed = (0.0, 0.0)
        me_ref = ctrl.step(float(w_ref[k]), m.w1, fed[0], fed[1])
        cmd[k] = held = np.array([me_ref, fed[0], fed[1]])
        if not math.isfinite(me_ref):
            return LoopResult(w_ref, meas, state, cmd, est, k,
                              f"controller output is not finite at t = {k * Ts:.4f} s",
                              delivered[:k], valid)
        plant.advance(me_ref, mLa[k], mLp[k])
    return LoopResult(w_ref, meas, state, cmd, est, n, "", delivered, valid)
