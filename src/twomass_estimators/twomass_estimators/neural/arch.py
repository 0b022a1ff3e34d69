"""The networks of eq. 11: layout of the weight vector, and the one numpy forward pass.

    FF:  y = b2 + sum_j v_j tanh(b1_j + sum_i W1_ji x_i)          (MATLAB feedforwardnet)
    CF:  y = FF + sum_i Wd_i x_i                                   (MATLAB cascadeforwardnet)
    linear: y = b2 + sum_i Wd_i x_i                                (least-squares baseline)

All weights and biases live in one vector ``theta`` so that training and pruning treat
every connection alike; ``mask`` (1 = connection present) marks the pruned ones, which
stay exactly zero. ``Arch`` fixes the layout (``slices``), for numpy and torch alike.

``forward`` is the only numpy evaluation of eq. 11: whole runs (``Arch.predict``, in
the normalised space of ``norm.Normalisation``) and the estimator's single samples
(``infer``, normalisation and input design folded into the weights) both call it.
The torch copy used for training is ``nets.NetSpec.forward``; a test ties the two.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from twomass_common.errors import ModelFileError

__all__ = ["ARCHS", "PARTS", "Arch", "Layers", "forward", "stack"]

ARCHS = ("ff", "cf", "linear")
PARTS = ("W1", "b1", "v", "b2", "Wd")


@dataclass(frozen=True)
class Arch:
    """Architecture: kind, inputs d, hidden units; fixes the layout of ``theta``."""

    arch: str
    d: int
    hidden: int

    def __post_init__(self) -> None:
        """Reject impossible architectures with one line."""
        if self.arch not in ARCHS:
            raise ModelFileError(f"architecture {self.arch!r}: expected one of "
                                 f"{', '.join(ARCHS)}")
        if self.d < 1 or self.hidden < 0 or (self.arch != "linear" and self.hidden < 1):
            raise ModelFileError(f"architecture {self.arch} {self.d}-{self.hidden}-1: "
                                 "expected at least one input and one hidden unit")

    @property
    def h(self) -> int:
        """Hidden units actually present (0 for the linear model)."""
        return 0 if self.arch == "linear" else self.hidden

    @property
    def n_direct(self) -> int:
        """Direct input-to-output weights (CF and linear)."""
        return 0 if self.arch == "ff" else self.d

    @property
    def size(self) -> int:
        """Length of theta: W1 (h*d), b1 (h), v (h), b2 (1), Wd (d for CF and linear)."""
        return self.h * self.d + 2 * self.h + 1 + self.n_direct

    def shapes(self) -> dict[str, tuple[int, ...]]:
        """Shape of each named part of theta."""
        return {"W1": (self.h, self.d), "b1": (self.h,), "v": (self.h,), "b2": (1,),
                "Wd": (self.n_direct,)}

    @cached_property
    def slices(self) -> dict[str, slice]:
        """Where each named part of ``shapes`` sits in theta, in the order of ``PARTS``."""
        out: dict[str, slice] = {}
        i = 0
        for name, shape in self.shapes().items():
            n = int(np.prod(shape))
            out[name] = slice(i, i + n)
            i += n
        return out

    def label(self) -> str:
        """Text such as ``ff 6-8-1``."""
        return f"{self.arch} {self.d}-{self.h}-1" if self.h else f"{self.arch} {self.d}-1"

    def split(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """Named views of a flat vector, in the order of ``PARTS``."""
        shapes = self.shapes()
        return {name: np.asarray(theta[s]).reshape(shapes[name])
                for name, s in self.slices.items()}

    def join(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        """Inverse of ``split``."""
        return np.concatenate([np.asarray(parts[n], dtype=float).ravel()
                               for n in self.shapes()])

    def init(self, rng: np.random.Generator) -> np.ndarray:
        """Nguyen-Widrow hidden layer (inputs ~ [-1, 1]), small random output weights."""
        h, d = self.h, self.d
        parts = {"W1": np.zeros((h, d)), "b1": np.zeros(h), "v": np.zeros(h),
                 "b2": np.zeros(1), "Wd": np.zeros(self.n_direct)}
        if h:
            beta = 0.7 * h ** (1.0 / d)
            W = rng.uniform(-1.0, 1.0, (h, d))
            parts["W1"] = W * (beta / np.linalg.norm(W, axis=1, keepdims=True))
            # Biases spread the units' active regions evenly over the input range.
            parts["b1"] = beta * np.linspace(-1.0, 1.0, h) * np.sign(W[:, 0])
            parts["v"] = rng.uniform(-0.5, 0.5, h)
        return self.join(parts)

    def init_linear(self, rng: np.random.Generator, lin: np.ndarray,
                    scale: float = 0.1) -> np.ndarray:
        """Nguyen-Widrow weights, with the least-squares linear map ``lin`` = [b, w] built in.

        CF: the direct weights are the linear map. FF: hidden unit 0 carries it in the
        near-linear part of tanh (input weights ``scale`` w, output weight 1/scale), so
        training starts from the linear optimum instead of from nothing.
        """
        parts = self.split(self.init(rng).copy())
        b, w = float(lin[0]), np.asarray(lin[1:], dtype=float)
        if self.n_direct:
            parts["Wd"][:] = w
            parts["b2"][0] = b
        else:
            parts["W1"][0] = scale * w
            parts["b1"][0] = 0.0
            parts["v"][0] = 1.0 / scale
            parts["b2"][0] = b
        return self.join(parts)

    def predict(self, theta: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Normalised outputs [N] for normalised inputs X [N, d], in numpy."""
        return forward(stack([self.split(theta)], self.d), X)[:, 0]


class Layers:
    """Eq. 11 of o networks that read the same d inputs, stacked into two products.

    Rows 0..o-1 of ``M`` and ``m`` are the direct part Wd x + b2 of each output (zero
    weights for FF), the rows after them the net inputs W1 x + b1 of every hidden unit
    of every network; ``V`` [o, H] holds each network's output weights v in its own
    columns. Stacked, the estimator computes both targets with one product per layer.
    """

    __slots__ = ("M", "MT", "V", "VT", "hidden", "iy", "iz", "m", "outputs")

    def __init__(self, M: np.ndarray, m: np.ndarray, V: np.ndarray) -> None:
        """Hold M [o + H, d], m [o + H], V [o, H] and the views ``forward`` uses."""
        if M.ndim != 2 or m.shape != (M.shape[0],) or V.ndim != 2 or \
                V.shape[0] + V.shape[1] != M.shape[0]:
            raise ValueError(f"layers M {M.shape}, m {m.shape}, V {V.shape} do not fit")
        self.M, self.m, self.V = M, m, V
        # Transposed views, made once: x @ M.T is the product the estimator runs per sample.
        self.MT, self.VT = M.T, V.T
        self.outputs, self.hidden = V.shape
        # Index of the outputs' and of the hidden units' part of z, for x [d] or X [N, d].
        self.iy = (Ellipsis, slice(None, self.outputs))
        self.iz = (Ellipsis, slice(self.outputs, None))

    def lifted(self, G: np.ndarray) -> Layers:
        """The same networks on inputs r with x = G r (eq. 10's matrix folded in)."""
        return Layers(self.M @ G, self.m, self.V)


def stack(parts: Sequence[Mapping[str, np.ndarray]], d: int) -> Layers:
    """Layers of networks on the same d inputs from their named parts (``Arch.split``)."""
    o = len(parts)
    H = sum(int(np.size(p["b1"])) for p in parts)
    M = np.zeros((o + H, d))
    m = np.zeros(o + H)
    V = np.zeros((o, H))
    r = 0
    for i, p in enumerate(parts):
        if np.size(p["Wd"]):
            M[i] = p["Wd"]
        m[i] = float(p["b2"][0])
        h = int(np.size(p["b1"]))
        M[o + r:o + r + h] = p["W1"]
        m[o + r:o + r + h] = p["b1"]
        V[i, r:r + h] = p["v"]
        r += h
    return Layers(M, m, V)


def forward(net: Layers, x: np.ndarray) -> np.ndarray:
    """Eq. 11: outputs [o] of one input vector x [d], or [N, o] of rows X [N, d]."""
    # Eq. 11, y = Wd x + b2 + v tanh(W1 x + b1): direct part and hidden net inputs in
    # one product z = M x + m, then y = z[:o] + V tanh(z[o:]).
    z = x @ net.MT
    z += net.m
    if net.hidden:
        return z[net.iy] + np.tanh(z[net.iz]) @ net.VT
    return z[net.iy]
