"""Kalman filter of [w1, w2, ms, mL] from the measured w1 and me (filterpy's KalmanFilter).

Q and R are per-sample variances [p.u.^2]; the defaults are tuned for the ``rig``
preset (``docs/estimators-model-based.md`` says how). The covariance update is
filterpy's Joseph form, and P is symmetrised after every step, so it stays symmetric
positive definite over arbitrarily long runs.

Start: the first sample after a reset sets the state, the drive taken to be in steady
state (``LinearObserver``), and P begins at the filter's steady-state covariance (the
discrete Riccati equation's) plus ``p0_torque`` on ms and mL, the uncertainty of that
steady-state guess. A broad P0 = p0 I there would map the first encoder count into a
jump of the w2 and ms estimates that, fed back, throws the torque command to its limit
at standstill.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.linalg import solve_discrete_are

from twomass_common.config import param
from twomass_estimators.observers.linear import LinearObserver, ModelConfig
from twomass_estimators.observers.model import N_X

__all__ = ["KalmanConfig", "KalmanEstimator", "steady_state_covariance"]

# One count of a 36000-pulse encoder per 1 ms at 1450 rpm, in p.u.
_COUNT = 0.0011494


@dataclass(frozen=True)
class KalmanConfig(ModelConfig):
    """Model, noise covariances and initial uncertainty of the Kalman filter."""

    q_w1: float = param(1e-10, "process noise variance of w1 per sample", unit="p.u.^2",
                        lo=0.0)
    q_w2: float = param(2e-7, "process noise variance of w2 per sample", unit="p.u.^2",
                        lo=0.0)
    q_ms: float = param(1e-9, "process noise variance of ms per sample", unit="p.u.^2",
                        lo=0.0)
    q_mL: float = param(2e-4, "random-walk variance of the load torque mL per sample",
                        unit="p.u.^2", lo=0.0)
    # A count difference of two floor() readings: triangular error, variance count^2 / 6.
    r: float = param(_COUNT ** 2 / 6.0, "measurement noise variance of w1", unit="p.u.^2",
                     lo=0.0, lo_open=True)
    p0: float = param(1.0, "variance of every state after set_state without a "
                      "covariance (a reset starts at the steady-state covariance)",
                      unit="p.u.^2", lo=0.0, lo_open=True)
    p0_torque: float = param(0.01, "variance of the start's shaft and load torque, taken "
                             "from the first sample as if the drive were in steady "
                             "state, added to the steady-state covariance",
                             unit="p.u.^2", lo=0.0)

    def start_covariance(self, P_steady: np.ndarray | None) -> np.ndarray:
        """P after a reset: the steady-state P plus p0_torque on ms and mL (else p0 I)."""
        if P_steady is None:
            return np.eye(N_X) * self.p0
        return P_steady + np.diag([0.0, 0.0, self.p0_torque, self.p0_torque])


def steady_state_covariance(F: np.ndarray, H: np.ndarray, Q: np.ndarray,
                            R: np.ndarray) -> np.ndarray | None:
    """The a-posteriori covariance the filter converges to; None if the DARE has none."""
    try:
        Pp = solve_discrete_are(F.T, H.T, Q, R)  # a-priori
    except (np.linalg.LinAlgError, ValueError):
        return None
    S = H @ Pp @ H.T + R
    P = Pp - Pp @ H.T @ np.linalg.solve(S, H @ Pp)
    P = 0.5 * (P + P.T)
    return P if np.all(np.isfinite(P)) else None


class KalmanEstimator(LinearObserver):
    """The linear Kalman filter as an ``Estimator``; the paper's reference on the rig."""

    name = "kalman"
    start_from_first_sample = True

    def __init__(self, cfg: KalmanConfig | None = None) -> None:
        """Build the filter of ``cfg`` (default: tuned for the ``rig`` preset)."""
        self.cfg = cfg or KalmanConfig()
        self.cfg.check("kalman")
        super().__init__(self.cfg)
        m = self.model
        kf = KalmanFilter(dim_x=N_X, dim_z=1, dim_u=1)
        kf.F = m.Ad.copy()
        kf.B = m.Bd.copy()
        kf.H = m.H.copy()
        c = self.cfg
        kf.Q = np.diag([c.q_w1, c.q_w2, c.q_ms, c.q_mL])
        kf.R = np.array([[c.r]])
        self.kf = kf
        self.reset()

    def reset(self) -> None:
        """Back to rest at the steady-state covariance; the first sample sets the state."""
        super().reset()
        kf = self.kf
        kf.P = self.cfg.start_covariance(steady_state_covariance(kf.F, kf.H, kf.Q, kf.R))

    def set_state(self, x: np.ndarray, P: np.ndarray | None = None) -> None:
        """Set the estimate [w1, w2, ms, mL] and its covariance (default p0 I)."""
        self._first = False
        self.kf.x = np.asarray(x, dtype=float).reshape(N_X, 1).copy()
        self.kf.P = np.eye(N_X) * self.cfg.p0 if P is None else np.array(P, dtype=float)

    def _start(self, x: np.ndarray) -> None:
        self.kf.x = np.asarray(x, dtype=float).reshape(N_X, 1).copy()

    @property
    def x(self) -> np.ndarray:
        """The current estimate [w1, w2, ms, mL] [p.u.]."""
        return self.kf.x[:, 0]

    @property
    def P(self) -> np.ndarray:
        """The current error covariance [p.u.^2]."""
        return self.kf.P

    def _predict(self, u: float) -> None:
        self.kf.predict(u=u)

    def _correct(self, z: float) -> None:
        kf = self.kf
        kf.update(z)
        # Joseph form keeps P positive; rounding can still make it drift from symmetry.
        kf.P = 0.5 * (kf.P + kf.P.T)

    def _estimate(self) -> tuple[float, float]:
        x = self.kf.x
        return float(x[1, 0]), float(x[2, 0])
