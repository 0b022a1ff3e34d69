"""Extended Kalman filter that also estimates the load inertia: [w1, w2, ms, mL, g]. Numpy.

g = T2_model / T2 is the load's inverse inertia relative to the model's (1: the model's
T2), a slowly varying random-walk state; eq. 2 becomes dw2/dt = g (ms - mL) / T2_model,
so the state equation is bilinear in g and the filter is an EKF. The sampled model
(exact zero-order hold, mean-speed output, as ``model.discretise``) is tabulated once on
a logarithmic grid of g and interpolated linearly at every step; the slope of that
interpolation is the Jacobian with respect to g. g is kept inside the grid.

Everything else is the linear Kalman filter's (``kalman.py``): input averaging over the
period, motor-friction compensation, Joseph-form covariance update, symmetrised P, the
start (the linear filter's start covariance at the model's T2, p0_g for g; the state
from the first sample). The T2 estimate is ``T2_hat``. Q and R are per-sample
variances [p.u.^2]; the defaults are tuned on the ``rig`` preset (docs/robustness.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twomass_common.config import param
from twomass_common.errors import ConfigError
from twomass_estimators.observers.kalman import KalmanConfig, steady_state_covariance
from twomass_estimators.observers.linear import LinearObserver
from twomass_estimators.observers.model import N_X, discretise

__all__ = ["KalmanAdaptiveConfig", "KalmanAdaptiveEstimator"]

N_A = N_X + 1  # augmented state: [w1, w2, ms, mL, g]
X_G = N_X


@dataclass(frozen=True)
class KalmanAdaptiveConfig(KalmanConfig):
    """The Kalman filter's settings plus the random walk and range of g = T2_model / T2."""

    q_g: float = param(1e-7, "random-walk variance of g = T2_model / T2 per sample",
                       lo=0.0)
    p0_g: float = param(0.05, "initial variance of g", lo=0.0, lo_open=True)
    T2_min: float = param(0.25, "smallest load inertia the filter may conclude, as a "
                          "factor of the model's T2", lo=0.0, lo_open=True)
    T2_max: float = param(4.0, "largest load inertia the filter may conclude, as a "
                          "factor of the model's T2", lo=0.0, lo_open=True)
    grid: int = param(49, "points of the tabulated model over [T2_min, T2_max]", lo=3,
                      hi=10000)

    def check(self, section: str) -> None:
        """The Kalman filter's checks, and T2_min < 1 < T2_max."""
        super().check(section)
        if not (self.T2_min < 1.0 < self.T2_max):
            raise ConfigError(f"parameters '{section}.T2_min' = {self.T2_min}, "
                              f"'{section}.T2_max' = {self.T2_max}: expected T2_min < 1 < "
                              "T2_max (factors of the model's T2)")


class KalmanAdaptiveEstimator(LinearObserver):
    """The EKF over [w1, w2, ms, mL, T2_model / T2] as an ``Estimator``."""

    name = "kalman_adaptive"
    start_from_first_sample = True

    def __init__(self, cfg: KalmanAdaptiveConfig | None = None) -> None:
        """Tabulate the sampled model over g and set up the filter of ``cfg``."""
        self.cfg = cfg or KalmanAdaptiveConfig()
        c = self.cfg
        c.check("kalman_adaptive")
        super().__init__(c)
        # g from 1/T2_max to 1/T2_min, evenly in log g (1 is a grid point for the default
        # range and an odd ``grid``).
        lo, hi = math.log(1.0 / c.T2_max), math.log(1.0 / c.T2_min)
        g = np.exp(np.linspace(lo, hi, c.grid))
        self._g = g
        self._lg0, self._dlg = lo, (hi - lo) / (c.grid - 1)
        models = [discretise(c.T1, c.T2 / gi, c.Tc, c.Ts, method=c.discretisation,
                             mean_speed=c.mean_speed) for gi in self._g]
        # Per grid point: [Ad | Bd] [4, 5] and [H | D] [5].
        self._AB = np.stack([np.hstack([m.Ad, m.Bd]) for m in models])
        self._HD = np.stack([np.append(m.H[0], m.D) for m in models])
        self._Q = np.diag([c.q_w1, c.q_w2, c.q_ms, c.q_mL, c.q_g])
        self._r = c.r
        self._xa = np.zeros(N_A)
        self._P = np.eye(N_A)
        self._u = 0.0
        # Work arrays, reused at every step.
        self._xu = np.zeros(N_A)  # [w1, w2, ms, mL, u]
        self._F = np.eye(N_A)
        self._h = np.zeros(N_A)
        self._I = np.eye(N_A)
        # Start covariance: the linear filter's steady state at the model's T2 (g = 1), g
        # uncorrelated with it (at rest g is not observable).
        m = self.model
        P0 = np.diag([c.p0] * N_X + [c.p0_g])
        P0[:N_X, :N_X] = c.start_covariance(steady_state_covariance(
            m.Ad, m.H, self._Q[:N_X, :N_X], np.array([[c.r]])))
        self._P0 = P0
        self.reset()

    def reset(self) -> None:
        """Back to rest at the start covariance; the first sample sets the state."""
        super().reset()
        self._P = self._P0.copy()

    def set_state(self, x: np.ndarray, P: np.ndarray | None = None, g: float = 1.0) -> None:
        """Set [w1, w2, ms, mL], g (default 1: the model's T2) and the covariance."""
        self._first = False
        self._xa = np.append(np.asarray(x, dtype=float).reshape(N_X), g)
        if P is None:
            P = np.diag([self.cfg.p0] * N_X + [self.cfg.p0_g])
        self._P = np.array(P, dtype=float)

    def _start(self, x: np.ndarray) -> None:
        self._xa[:N_X] = x

    @property
    def x(self) -> np.ndarray:
        """The current estimate [w1, w2, ms, mL] [p.u.]."""
        return self._xa[:N_X]

    @property
    def g(self) -> float:
        """The current estimate of T2_model / T2."""
        return float(self._xa[X_G])

    @property
    def T2_hat(self) -> float:
        """The current estimate of the load's mechanical time constant T2 [s]."""
        return self.cfg.T2 / self.g

    @property
    def P(self) -> np.ndarray:
        """The current error covariance of the augmented state."""
        return self._P

    def _at(self, table: np.ndarray, g: float) -> tuple[np.ndarray, np.ndarray]:
        """The tabulated rows at g, linearly interpolated, and their slope d/dg."""
        gs = self._g
        # Evenly spaced in log g: the interval is found without a search.
        i = min(max(int((math.log(g) - self._lg0) / self._dlg), 0), gs.size - 2)
        d = (table[i + 1] - table[i]) / (gs[i + 1] - gs[i])
        return table[i] + (g - gs[i]) * d, d

    def _predict(self, u: float) -> None:
        self._u = u
        xa, xu, F = self._xa, self._xu, self._F
        AB, dAB = self._at(self._AB, float(xa[X_G]))
        xu[:N_X] = xa[:N_X]
        xu[N_X] = u
        F[:N_X, :N_X] = AB[:, :N_X]
        F[:N_X, X_G] = dAB @ xu  # d x(k) / d g
        xa[:N_X] = AB @ xu
        P = F @ self._P @ F.T
        P += self._Q
        self._P = P

    def _correct(self, z: float) -> None:
        # ``step`` removed the model's D u; this filter's D depends on g, so use its own.
        xa, P = self._xa, self._P
        z += self.model.D * self._u
        HD, dHD = self._at(self._HD, float(xa[X_G]))
        xu, h = self._xu, self._h
        xu[:N_X] = xa[:N_X]
        xu[N_X] = self._u
        h[:N_X] = HD[:N_X]
        h[X_G] = dHD @ xu
        Ph = P @ h
        s = float(h @ Ph) + self._r
        k = Ph / s
        xa += k * (z - float(HD @ xu))
        # Joseph form, P = (I - k h) P (I - k h)' + k r k', then symmetrised.
        IKH = self._I - np.outer(k, h)
        P = IKH @ P @ IKH.T + self._r * np.outer(k, k)
        self._P = 0.5 * (P + P.T)
        g_lo, g_hi = float(self._g[0]), float(self._g[-1])
        if not g_lo <= xa[X_G] <= g_hi:
            xa[X_G] = min(max(float(xa[X_G]), g_lo), g_hi)

    def _estimate(self) -> tuple[float, float]:
        x = self._xa
        return float(x[1]), float(x[2])
