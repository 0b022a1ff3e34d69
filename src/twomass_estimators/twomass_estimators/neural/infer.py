"""The neural (and linear) estimator at run time: numpy only, one sample at a time.

Normalisation and the input design's matrix (eq. 10) are folded into the weights once,
so a step is: push (w1, me) into the input history, then eq. 11 as ``arch.forward``
computes it, two products and one tanh. Both targets share one input stream and one
stacked hidden layer when their input designs agree. No torch import here or in
anything this module imports.
"""

from __future__ import annotations

import math

import numpy as np

from twomass_estimators.base import MAX_GAP, SETTLE
from twomass_estimators.neural.arch import Layers, forward, stack
from twomass_estimators.neural.features import InputDesign, InputStream
from twomass_estimators.neural.modelfile import NeuralModel

__all__ = ["NeuralEstimator"]


def _folded(m: NeuralModel) -> dict[str, np.ndarray]:
    """The model's parts (``Arch.split`` names) in p.u.: normalisation folded in."""
    p = m.arch.split(m.theta * m.mask)
    xo, xs, yo, ys = m.norm.x_offset, m.norm.x_scale, m.norm.y_offset, m.norm.y_scale
    W = p["W1"] / xs
    b = p["b1"] - W @ xo
    v = ys * p["v"]
    D = np.zeros(m.arch.d)
    if m.arch.n_direct:
        D = ys * p["Wd"] / xs
    c = ys * float(p["b2"][0]) + yo - D @ xo
    return {"W1": W, "b1": b, "v": v, "b2": np.array([c]), "Wd": D}


class NeuralEstimator:
    """Estimator of (w2, ms) from two models, one per target (``base.Estimator``)."""

    def __init__(self, name: str, w2: NeuralModel, ms: NeuralModel) -> None:
        """Build the run-time form of the two models."""
        self.name = name
        self.models = {"w2": w2, "ms": ms}
        self.connections: int | None = (None if w2.arch.arch == "linear" else
                                        w2.connections + ms.connections)
        self._shared = w2.design == ms.design
        groups = [[w2, ms]] if self._shared else [[w2], [ms]]
        designs: list[InputDesign] = [g[0].design for g in groups]
        self._streams = [InputStream(d) for d in designs]
        # Each stream's networks read its raw history r directly: x = lift r (eq. 10).
        self._nets: list[Layers] = [
            stack([_folded(m) for m in g], g[0].arch.d).lifted(s.lift)
            for g, s in zip(groups, self._streams, strict=True)]
        # Bound once: attribute look-ups are a visible share of a 3-5 us step.
        self._push = [s.push_raw for s in self._streams]
        self._net = self._nets[0]
        self._push0 = self._push[0]
        self.max_gap = MAX_GAP  # periods bridged at most
        # Samples not valid after a re-initialisation: twice SETTLE. A window restarts
        # filled with its first sample, which a running drive's history is not, and the
        # Laguerre filter banks forget it only over a few of their time constants (the
        # robust cascade network was still 0.052 p.u. off 41 samples after a restart);
        # the observer design's Kalman filters restart from a steady-state guess too.
        self.settle = 2 * SETTLE
        self._held: tuple[float, float] | None = None  # last finite (w1, me)
        self._unsettled = 0
        self._pending = 0  # missed samples to fill before the next one

    def reset(self) -> None:
        """Forget the history: the next step is sample 0 of a new run."""
        for s in self._streams:
            s.reset()
        self._held = None
        self._unsettled = 0
        self._pending = 0

    def _fill(self, w1: float, me: float) -> None:
        """Push the missed samples: w1 on the line from the held sample to this one, me
        at this one's value (a converter holds its last command over the gap, and the
        torque loop, far faster than a period, is there from the gap's first sample:
        a torque on the line would read as shaft torque that never was)."""
        n, self._pending = self._pending, 0
        assert self._held is not None
        w1a = self._held[0]
        for j in range(1, n + 1):
            f = j / (n + 1)
            for push in self._push:
                push(w1a + f * (w1 - w1a), me)

    @property
    def valid(self) -> bool:
        """Whether the newest estimate may be fed back (settled since a re-initialisation)."""
        return self._unsettled == 0

    def bridge(self, n: int) -> bool:
        """n periods were missed before the next sample: the windows are filled.

        Every input stream (delay line or Laguerre filter bank) takes n samples, pushed
        when the next sample arrives, so the windows keep one spacing: w1 on the straight
        line from the held (last) sample to the next one, me at the next one's value.
        A gap longer than ``max_gap`` re-initialises instead (False): the next sample is
        sample 0 of the windows, and the estimate is not valid for ``settle`` samples.
        """
        if n <= 0:
            return True
        if n > self.max_gap or self._held is None:
            self.reset()
            self._unsettled = self.settle
            return False
        self._pending = n
        return True

    def step(self, w1: float, me: float) -> tuple[float, float]:
        """Return (w2_hat, ms_hat) [p.u.]; a non-finite input gives NaN, history kept."""
        if not (math.isfinite(w1) and math.isfinite(me)):
            return math.nan, math.nan
        if self._pending:
            self._fill(w1, me)
        self._held = (w1, me)
        if self._unsettled:
            self._unsettled -= 1
        if self._shared:
            w2_hat, ms_hat = forward(self._net, self._push0(w1, me)).tolist()
            return w2_hat, ms_hat
        a = forward(self._net, self._push0(w1, me))
        b = forward(self._nets[1], self._push[1](w1, me))
        return float(a[0]), float(b[0])
