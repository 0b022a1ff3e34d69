"""The neural (and linear) estimator at run time: numpy only, one sample at a time.

Normalisation is folded into the weights once, so a step is: push (w1, me) into the
input history, one matrix-vector product per layer, tanh. Both targets share one input
stream and one stacked hidden layer when their input designs agree. No torch import
here or in anything this module imports.
"""

from __future__ import annotations

import math

import numpy as np

from twomass_estimators.neural.features import InputDesign, InputStream
from twomass_estimators.neural.modelfile import NeuralModel

__all__ = ["NeuralEstimator"]


def _folded(m: NeuralModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """(W [h, d], b [h], v [h], D [d], c) in p.u.: y = v tanh(W x + b) + D x + c."""
    p = m.arch.split(m.theta * m.mask)
    xo, xs, yo, ys = m.norm.x_offset, m.norm.x_scale, m.norm.y_offset, m.norm.y_scale
    W = p["W1"] / xs
    b = p["b1"] - W @ xo
    v = ys * p["v"]
    D = np.zeros(m.arch.d)
    if m.arch.n_direct:
        D = ys * p["Wd"] / xs
    c = ys * float(p["b2"][0]) + yo - D @ xo
    return W, b, v, D, c


class NeuralEstimator:
    """Estimator of (w2, ms) from two models, one per target (``base.Estimator``)."""

    def __init__(self, name: str, w2: NeuralModel, ms: NeuralModel) -> None:
        """Build the run-time form of the two models."""
        self.name = name
        self.models = {"w2": w2, "ms": ms}
        self.connections: int | None = (None if w2.arch.arch == "linear" else
                                        w2.connections + ms.connections)
        self._shared = w2.design == ms.design
        designs: list[InputDesign] = [w2.design] if self._shared else [w2.design, ms.design]
        self._streams = [InputStream(d) for d in designs]
        f2, fs = _folded(w2), _folded(ms)
        if self._shared:
            # One stacked hidden layer: rows of w2's units, then ms's.
            h2 = f2[0].shape[0]
            self._W = np.vstack([f2[0], fs[0]])
            self._b = np.concatenate([f2[1], fs[1]])
            self._V = np.zeros((2, self._W.shape[0]))
            self._V[0, :h2] = f2[2]
            self._V[1, h2:] = fs[2]
            D = np.vstack([f2[3], fs[3]])
            # Outputs' direct part and hidden net inputs in one product with the raw
            # history: z = M r + m, y = z[:2] + V tanh(z[2:]).
            self._M = np.vstack([D, self._W]) @ self._streams[0].lift
            self._m = np.concatenate([[f2[4], fs[4]], self._b])
            self._hidden = self._W.shape[0] > 0
        self._parts = [f2, fs]

    def reset(self) -> None:
        """Forget the history: the next step is sample 0 of a new run."""
        for s in self._streams:
            s.reset()

    def step(self, w1: float, me: float) -> tuple[float, float]:
        """Return (w2_hat, ms_hat) [p.u.]; a non-finite input gives NaN, history kept."""
        if not (math.isfinite(w1) and math.isfinite(me)):
            return math.nan, math.nan
        if self._shared:
            z = self._M @ self._streams[0].push_raw(w1, me)
            z += self._m
            if self._hidden:
                y = z[:2] + self._V @ np.tanh(z[2:])
                return float(y[0]), float(y[1])
            return float(z[0]), float(z[1])
        out = []
        for stream, (W, b, v, D, c) in zip(self._streams, self._parts, strict=True):
            x = stream.push(w1, me)
            y = float(D @ x) + c
            if W.shape[0]:
                y += float(v @ np.tanh(W @ x + b))
            out.append(y)
        return out[0], out[1]
