"""What every estimator offers, whatever its kind (network, Kalman filter, observer)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Estimator", "run_open_loop"]


@runtime_checkable
class Estimator(Protocol):
    """Estimates (w2, ms) at sample k from the measured w1(k) and me(k) and its history."""

    name: str
    # Nonzero weights of a network; None for estimators that are not networks.
    connections: int | None

    def reset(self) -> None:
        """Forget the history: the next step is sample 0 of a new run."""

    def step(self, w1: float, me: float) -> tuple[float, float]:
        """Return (w2_hat, ms_hat) [p.u.] for this sample; defined from sample 0 on."""
        ...


def run_open_loop(est: Estimator, w1: np.ndarray, me: np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """Feed a recorded run through an estimator sample by sample, as the node does."""
    est.reset()
    n = len(w1)
    w2_hat = np.empty(n)
    ms_hat = np.empty(n)
    step = est.step
    for k in range(n):
        w2_hat[k], ms_hat[k] = step(float(w1[k]), float(me[k]))
    return w2_hat, ms_hat
