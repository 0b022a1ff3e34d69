"""The linear least-squares baseline on the same inputs as the networks (the paper lacks it).

It is a model of architecture ``linear`` (no hidden layer), fitted in closed form by
``train.fit_linear`` and run by the same ``NeuralEstimator``; this module names it.
"""

from __future__ import annotations

from twomass_estimators.neural.infer import NeuralEstimator
from twomass_estimators.neural.modelfile import NeuralModel

__all__ = ["LinearEstimator"]


class LinearEstimator(NeuralEstimator):
    """Least-squares w2 and ms from the input vector of eq. 10 (or the model's design)."""

    def __init__(self, name: str, w2: NeuralModel, ms: NeuralModel) -> None:
        """Both models must be of architecture ``linear``."""
        super().__init__(name, w2, ms)
        self.connections = None
