"""Luenberger observer of [w1, w2, ms, mL] with gains from pole placement (scipy).

Predictor-corrector ("current") form, the same step as the Kalman filter's::

    x-(k) = Ad x(k-1) + Bd u(k)
    x(k)  = x-(k) + L (z(k) - D u(k) - H x-(k))

so the estimation error obeys e(k) = (I - L H) Ad e(k-1), whose eigenvalues are
placed at z_i = exp(p_i Ts) for the continuous-time observer poles p_i [1/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import place_poles

from twomass_common.config import param
from twomass_common.errors import ConfigError
from twomass_estimators.base import MAX_GAP
from twomass_estimators.observers.linear import LinearObserver, ModelConfig
from twomass_estimators.observers.model import N_X, StateSpace

__all__ = ["LuenbergerConfig", "LuenbergerEstimator", "observer_gain"]


@dataclass(frozen=True)
class LuenbergerConfig(ModelConfig):
    """Model and observer poles (four distinct negative reals, 1/s)."""

    p1: float = param(-110.0, "observer pole 1 (continuous time)", unit="1/s", hi=0.0)
    p2: float = param(-120.0, "observer pole 2 (continuous time)", unit="1/s", hi=0.0)
    p3: float = param(-130.0, "observer pole 3 (continuous time)", unit="1/s", hi=0.0)
    p4: float = param(-140.0, "observer pole 4 (continuous time)", unit="1/s", hi=0.0)

    @property
    def poles(self) -> tuple[float, float, float, float]:
        """The four continuous-time observer poles [1/s]."""
        return (self.p1, self.p2, self.p3, self.p4)


def observer_gain(model: StateSpace, poles_s: tuple[float, ...]) -> np.ndarray:
    """Return L [4x1] placing eig((I - L H) Ad) at exp(p Ts) for the poles p [1/s]."""
    if len(set(poles_s)) != len(poles_s) or any(not (p < 0.0) for p in poles_s):
        raise ConfigError(f"observer poles {list(poles_s)}: expected {N_X} distinct "
                          "negative numbers in 1/s (a single output cannot place a "
                          "repeated pole)")
    z = np.exp(np.array(poles_s) * model.Ts)
    # Duality: eig(Ad - L H Ad) = eig(Ad^T - (H Ad)^T L^T).
    res = place_poles(model.Ad.T, (model.H @ model.Ad).T, z)
    return np.asarray(res.gain_matrix).T.reshape(N_X, 1)


class LuenbergerEstimator(LinearObserver):
    """The classical observer baseline as an ``Estimator``."""

    name = "luenberger"
    # Without a covariance the observer cannot weigh a long open-loop prediction: its
    # fixed gain throws the first corrections after one past 50 missed periods.
    trust_gap = MAX_GAP

    def __init__(self, cfg: LuenbergerConfig | None = None) -> None:
        """Place the observer poles of ``cfg`` on its model."""
        self.cfg = cfg or LuenbergerConfig()
        self.cfg.check("luenberger")
        super().__init__(self.cfg)
        m = self.model
        self.L = observer_gain(m, self.cfg.poles)[:, 0]
        self._Ad = m.Ad
        self._Bd = m.Bd[:, 0]
        self._H = m.H[0]
        self._x = np.zeros(N_X)
        self.reset()

    @property
    def x(self) -> np.ndarray:
        """The current estimate [w1, w2, ms, mL] [p.u.]."""
        return self._x

    @property
    def error_matrix(self) -> np.ndarray:
        """(I - L H) Ad: the transition matrix of the estimation error."""
        return (np.eye(N_X) - np.outer(self.L, self._H)) @ self._Ad

    def set_state(self, x: np.ndarray) -> None:
        """Set the estimate [w1, w2, ms, mL]."""
        self._x = np.array(x, dtype=float).reshape(N_X)

    def _predict(self, u: float) -> None:
        self._x = self._Ad @ self._x + self._Bd * u

    def _correct(self, z: float) -> None:
        self._x = self._x + self.L * (z - float(self._H @ self._x))

    def _estimate(self) -> tuple[float, float]:
        return float(self._x[1]), float(self._x[2])
