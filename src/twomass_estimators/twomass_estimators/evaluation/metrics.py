"""The error measure of eq. 12 and the largest error. Numpy only.

The only implementation of eq. 12: training, pruning, evaluation, the study, train-all
and the demo summary all call ``eq12``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["eq12"]


def eq12(x: np.ndarray, x_hat: np.ndarray) -> dict[str, float]:
    """Eq. 12: mean |x - x_hat| * 100 % (x in p.u.), and max |x - x_hat| [p.u.].

    Samples where the true value is not finite are left out; a non-finite estimate is
    not: it makes both figures NaN, so a broken estimator cannot look good.
    """
    x = np.asarray(x, dtype=float)
    x_hat = np.asarray(x_hat, dtype=float)
    ok = np.isfinite(x)
    e = np.abs(x[ok] - x_hat[ok])
    if e.size == 0:
        return {"eq12_percent": float("nan"), "max_abs": float("nan")}
    # Eq. 12: the mean absolute error of a p.u. signal, in percent.
    return {"eq12_percent": float(e.mean() * 100.0), "max_abs": float(e.max())}
