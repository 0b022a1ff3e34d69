"""Targets and the normalisation a model keeps with it. Numpy only."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["TARGETS", "Normalisation"]

# What the estimators estimate: load speed and shaft torque [p.u.].
TARGETS = ("w2", "ms")


@dataclass(frozen=True)
class Normalisation:
    """z-scores of inputs and target: x_n = (x - x_offset) / x_scale."""

    x_offset: np.ndarray
    x_scale: np.ndarray
    y_offset: float
    y_scale: float

    @classmethod
    def fit(cls, X: np.ndarray, y: np.ndarray) -> Normalisation:
        """Mean and standard deviation of the training rows (constant columns kept at 1)."""
        sx = X.std(axis=0)
        sy = float(y.std())
        return cls(X.mean(axis=0), np.where(sx > 1e-12, sx, 1.0), float(y.mean()),
                   sy if sy > 1e-12 else 1.0)

    def to_dict(self) -> dict[str, Any]:
        """Plain form kept in the model file."""
        return {"x_offset": self.x_offset.tolist(), "x_scale": self.x_scale.tolist(),
                "y_offset": self.y_offset, "y_scale": self.y_scale}
