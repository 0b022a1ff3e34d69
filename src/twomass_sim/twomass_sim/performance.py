"""How well the closed loop follows its reference and how much the shaft twists. Numpy only.

The figures of merit of ``twomass experiment`` (docs/experiments.md), computed from the
per-sample signals of one run sampled at Ts (sample k at t_k = k Ts):

- ``itae``: integral of t |w_ref - w2| dt over the run (rectangle rule, t from 0).
- ``torsion_rms``: RMS of ms minus its 0.2 s centred moving average, i.e. of the
  shaft-torque oscillation with the slowly varying (load-carrying) part taken out;
  only samples with a full window on both sides count.
- ``overshoot_percent`` and ``settling_time_s``: per reference step (see ``steps``),
  the peak of w2 beyond the new reference value in the direction of the step, in % of
  the step size, and the time from the start of the step until |w2 - w_ref| stays
  within 2 % of the step size; each is the worst (largest) over the run's steps.

A step's response is judged from the first sample at which w_ref leaves its previous
plateau (a jump or the start of a ramp) up to the next reference change or the next
disturbance (a load torque change), whichever comes first, so a load step does not count
as part of the reference response.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SETTLING_BAND", "TORSION_WINDOW_S", "Step", "itae", "overshoot_percent",
           "performance", "settling_time_s", "steps", "torsion_rms"]

TORSION_WINDOW_S = 0.2  # s: the moving average that ms's oscillation is measured against
SETTLING_BAND = 0.02  # of the step size


@dataclass(frozen=True)
class Step:
    """One change of the reference: samples [start, end) are its response window."""

    start: int  # first sample whose w_ref differs from the old plateau
    end: int  # next reference change, next disturbance or the end of the run
    before: float  # w_ref of the old plateau [p.u.]
    after: float  # w_ref of the new plateau [p.u.]

    @property
    def size(self) -> float:
        """Signed step size [p.u.]."""
        return self.after - self.before


def itae(w_ref: np.ndarray, w2: np.ndarray, Ts: float) -> float:
    """Integral of t |w_ref - w2| dt over the run [p.u. s^2], t_k = k Ts."""
    e = np.abs(np.asarray(w_ref, dtype=float) - np.asarray(w2, dtype=float))
    t = np.arange(e.size) * Ts
    return float(np.sum(t * e) * Ts)


def torsion_rms(ms: np.ndarray, Ts: float, window_s: float = TORSION_WINDOW_S) -> float:
    """RMS of ms minus its centred moving average over ``window_s`` [p.u.].

    The window has 2 round(window_s / 2 Ts) + 1 samples (odd, so it is centred on a
    sample); samples closer than half a window to either end are left out. NaN for a run
    shorter than one window.
    """
    ms = np.asarray(ms, dtype=float)
    half = max(int(round(window_s / (2.0 * Ts))), 1)
    n = 2 * half + 1
    if ms.size < n:
        return float("nan")
    c = np.concatenate(([0.0], np.cumsum(ms)))
    mean = (c[n:] - c[:-n]) / n  # mean[i] is centred on sample i + half
    dev = ms[half:ms.size - half] - mean
    return float(np.sqrt(np.mean(dev * dev)))


def steps(w_ref: np.ndarray, disturbances: np.ndarray | None = None) -> list[Step]:
    """The reference steps of a run: each change from one constant plateau to the next.

    A change is a run of consecutive samples at which w_ref moves (one sample for a jump,
    the length of a ramp for a ramp); ``disturbances`` are sample indices (load torque
    changes) that end a step's response window early.
    """
    w = np.asarray(w_ref, dtype=float)
    if w.size < 2:
        return []
    tol = 1e-12 * max(1.0, float(np.max(np.abs(w))))
    moving = np.flatnonzero(np.abs(np.diff(w)) > tol) + 1  # samples that differ from k-1
    if moving.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(moving) > 1)
    starts = np.concatenate(([moving[0]], moving[breaks + 1]))
    lasts = np.concatenate((moving[breaks], [moving[-1]]))
    dist = np.sort(np.asarray(disturbances if disturbances is not None else [], dtype=int))
    out: list[Step] = []
    for i, (s, last) in enumerate(zip(starts, lasts, strict=True)):
        end = int(starts[i + 1]) if i + 1 < starts.size else w.size
        later = dist[dist > s]
        if later.size:
            end = min(end, int(later[0]))
        before, after = float(w[s - 1]), float(w[last])
        if abs(after - before) > tol:
            out.append(Step(int(s), end, before, after))
    return out


def overshoot_percent(w_ref: np.ndarray, w2: np.ndarray, step: Step) -> float:
    """Peak of w2 beyond the step's new reference, in the step's direction, in % of it."""
    del w_ref  # the new plateau value is the step's own
    seg = np.asarray(w2[step.start:step.end], dtype=float)
    if seg.size == 0:
        return float("nan")
    beyond = float(np.max(math.copysign(1.0, step.size) * (seg - step.after)))
    return max(beyond, 0.0) / abs(step.size) * 100.0


def settling_time_s(w_ref: np.ndarray, w2: np.ndarray, step: Step, Ts: float,
                    band: float = SETTLING_BAND) -> float:
    """Time from the step's start until |w2 - w_ref| stays within ``band`` of the step size.

    NaN when w2 is still outside the band at the end of the step's window (it did not
    settle before the next event); 0 when it never left the band.
    """
    e = np.abs(np.asarray(w2[step.start:step.end], dtype=float)
               - np.asarray(w_ref[step.start:step.end], dtype=float))
    if e.size == 0:
        return float("nan")
    out = np.flatnonzero(~(e <= band * abs(step.size)))  # NaN counts as outside
    if out.size == 0:
        return 0.0
    if out[-1] == e.size - 1:
        return float("nan")
    return float((out[-1] + 1) * Ts)


def performance(w_ref: np.ndarray, w2: np.ndarray, ms: np.ndarray, Ts: float,
                disturbances: np.ndarray | None = None) -> dict[str, float]:
    """Every figure of merit of one run (module docstring); NaN where one is undefined."""
    st = steps(w_ref, disturbances)
    over = [overshoot_percent(w_ref, w2, s) for s in st]
    settle = [settling_time_s(w_ref, w2, s, Ts) for s in st]
    # max() of a list with NaN depends on the order; a NaN (not settled) must win.
    worst_settle = (float("nan") if not settle or any(math.isnan(x) for x in settle)
                    else max(settle))
    return {
        "itae": itae(w_ref, w2, Ts),
        "overshoot_percent": max(over) if over and not any(map(math.isnan, over))
        else float("nan"),
        "settling_time_s": worst_settle,
        "torsion_rms": torsion_rms(ms, Ts),
    }
