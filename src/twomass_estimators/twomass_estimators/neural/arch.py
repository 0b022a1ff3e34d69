"""Layout of a network's flat weight vector and its numpy forward pass (no torch).

    FF:  y = b2 + sum_j v_j tanh(b1_j + sum_i W1_ji x_i)          (MATLAB feedforwardnet)
    CF:  y = FF + sum_i Wd_i x_i                                   (MATLAB cascadeforwardnet)
    linear: y = b2 + sum_i Wd_i x_i                                (least-squares baseline)

x and y are normalised (``dataset.Normalisation``). All weights and biases live in one
vector ``theta`` so that training and pruning treat every connection alike; ``mask``
(1 = connection present) marks the pruned ones, which stay exactly zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twomass_common.errors import ModelFileError

__all__ = ["ARCHS", "PARTS", "Arch"]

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

    def label(self) -> str:
        """Text such as ``ff 6-8-1``."""
        return f"{self.arch} {self.d}-{self.h}-1" if self.h else f"{self.arch} {self.d}-1"

    def split(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """Named views of a flat vector, in the order of ``PARTS``."""
        out: dict[str, np.ndarray] = {}
        i = 0
        for name, shape in self.shapes().items():
            n = int(np.prod(shape))
            out[name] = np.asarray(theta[i:i + n]).reshape(shape)
            i += n
        return out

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
        p = self.split(theta)
        y = np.full(X.shape[0], float(p["b2"][0]))
        if self.h:
            y = y + np.tanh(X @ p["W1"].T + p["b1"]) @ p["v"]
        if self.n_direct:
            y = y + X @ p["Wd"]
        return y
