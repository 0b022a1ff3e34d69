"""Reduced-order (Gopinath) observer of [w2, ms, mL] from the measured w1 and me. Numpy only.

The model is the observers' linear two-mass model (eqs. 1-3 with a constant load torque
mL), sampled at Ts by ``twomass_estimators.observers.model``. Its output row H says what
the encoder reports (w1 at t_k, or its mean over the period). Coordinates
``z = T x`` with ``T = [H; e2; e3; e4]`` make that output a state of its own::

    z = [z1, zr],   z1 = H x (measured),   zr = [w2, ms, mL] (to be estimated)
    z(k) = F z(k-1) + G u(k),   F = T Ad T^-1,   G = T Bd

Row 1 of the model is a measurement of zr(k-1):
``z1(k) - F11 z1(k-1) - G1 u(k) = F12 zr(k-1)``. The observer runs the rows of zr and
corrects them with that row's residual::

    zr(k) = F22 zr(k-1) + F21 z1(k-1) + G2 u(k)
            + L (z1(k) - F11 z1(k-1) - G1 u(k) - F12 zr(k-1))

so the error of zr obeys er(k) = (F22 - L F12) er(k-1): three poles, placed at
z_i = exp(p_i Ts) by Ackermann's formula, and no error at all on the measured z1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twomass_common.config import param
from twomass_common.errors import ConfigError
from twomass_estimators.observers.linear import LinearObserver, ModelConfig
from twomass_estimators.observers.model import N_X, StateSpace

__all__ = ["Partition", "ReducedObserver", "ReducedObserverConfig", "partition",
           "reduced_gain"]

N_R = N_X - 1  # estimated states: w2, ms, mL


@dataclass(frozen=True)
class ReducedObserverConfig(ModelConfig):
    """Model (the Kalman filter's and Luenberger observer's fields) and three observer poles."""

    p1: float = param(-60.0, "observer pole 1 (continuous time)", unit="1/s", hi=0.0)
    p2: float = param(-65.0, "observer pole 2 (continuous time)", unit="1/s", hi=0.0)
    p3: float = param(-70.0, "observer pole 3 (continuous time)", unit="1/s", hi=0.0)

    @property
    def poles(self) -> tuple[float, float, float]:
        """The three continuous-time observer poles [1/s]."""
        return (self.p1, self.p2, self.p3)

    def check(self, section: str) -> None:
        """The model's checks, and every pole strictly negative (a pole at 0 never decays)."""
        super().check(section)
        for i, p in enumerate(self.poles, 1):
            if not p < 0.0:
                raise ConfigError(f"parameter '{section}.p{i}' = {p} 1/s: expected < 0 1/s "
                                  "(a stable observer pole)")


@dataclass(frozen=True)
class Partition:
    """The sampled model in the coordinates z = T x = [z1 (measured), zr (estimated)]."""

    T: np.ndarray  # [4, 4]
    F11: float
    F12: np.ndarray  # [3]
    F21: np.ndarray  # [3]
    F22: np.ndarray  # [3, 3]
    G1: float
    G2: np.ndarray  # [3]


def partition(model: StateSpace) -> Partition:
    """Split ``model`` into the measured output z1 = H x and the rest zr = [w2, ms, mL]."""
    H = model.H[0]
    if not abs(H[0]) > 1e-9:
        raise ConfigError(f"reduced observer: the output row H = {H.tolist()} does not "
                          "contain w1 (expected a model whose output is the motor speed)")
    T = np.eye(N_X)
    T[0] = H
    F = T @ model.Ad @ np.linalg.inv(T)
    G = T @ model.Bd[:, 0]
    return Partition(T, float(F[0, 0]), F[0, 1:].copy(), F[1:, 0].copy(), F[1:, 1:].copy(),
                     float(G[0]), G[1:].copy())


def reduced_gain(part: Partition, poles_s: tuple[float, ...], Ts: float) -> np.ndarray:
    """Return L [3] placing eig(F22 - L F12) at exp(p Ts) for the poles p [1/s] (Ackermann)."""
    if len(poles_s) != N_R or any(not (math.isfinite(p) and p < 0.0) for p in poles_s):
        raise ConfigError(f"reduced observer poles {list(poles_s)}: expected {N_R} "
                          "negative numbers in 1/s")
    A, c = part.F22, part.F12
    # Ackermann is shift-invariant; A - I keeps the powers of a near-identity A apart.
    As = A - np.eye(N_R)
    O = np.vstack([c, c @ As, c @ As @ As])
    if np.linalg.matrix_rank(O) < N_R:
        raise ConfigError("reduced observer: [w2, ms, mL] is not observable from w1 with "
                          "this model (expected T1, T2, Tc > 0)")
    phi = np.eye(N_R)
    for z in np.exp(np.array(poles_s) * Ts):
        phi = phi @ (As - (z - 1.0) * np.eye(N_R))
    return np.asarray(phi @ np.linalg.solve(O, np.eye(N_R)[:, -1]))


class ReducedObserver(LinearObserver):
    """The reduced-order observer as an ``Estimator``; w1 is taken as measured, not estimated.

    ``LinearObserver.step`` supplies the input handling shared with ``kalman`` and
    ``luenberger``: the period-mean torque, motor friction compensation and the
    rejection of non-finite samples (a NaN w1 is a prediction from the model only).
    """

    name = "reduced_observer"

    def __init__(self, cfg: ReducedObserverConfig | None = None) -> None:
        """Sample the model of ``cfg``, partition it and place the three poles."""
        self.cfg = cfg or ReducedObserverConfig()
        self.cfg.check("reduced_observer")
        super().__init__(self.cfg)
        self.part = partition(self.model)
        self.L = reduced_gain(self.part, self.cfg.poles, self.cfg.Ts)
        self._Tinv = np.linalg.inv(self.part.T)
        self._z1 = 0.0  # p.u., the measured output H x of the last sample
        self._zr = np.zeros(N_R)  # p.u., [w2, ms, mL]
        self.reset()

    @property
    def error_matrix(self) -> np.ndarray:
        """F22 - L F12: the transition matrix of the error of [w2, ms, mL]."""
        return self.part.F22 - np.outer(self.L, self.part.F12)

    @property
    def x(self) -> np.ndarray:
        """The current estimate [w1, w2, ms, mL] [p.u.] (w1 at t_k, from z1 and zr)."""
        return self._Tinv @ np.concatenate(([self._z1], self._zr))

    def set_state(self, x: np.ndarray) -> None:
        """Set the estimate [w1, w2, ms, mL]; w1 enters only through z1 = H x."""
        z = self.part.T @ np.asarray(x, dtype=float).reshape(N_X)
        self._z1, self._zr = float(z[0]), z[1:].copy()

    def _predict(self, u: float) -> None:
        p = self.part
        z1 = p.F11 * self._z1 + float(p.F12 @ self._zr) + p.G1 * u
        self._zr = p.F22 @ self._zr + p.F21 * self._z1 + p.G2 * u
        self._z1 = z1

    def _correct(self, z: float) -> None:
        # The residual of row 1 is F12 (zr(k-1) - zr_hat(k-1)) plus measurement noise.
        self._zr = self._zr + self.L * (z - self._z1)
        self._z1 = z

    def _estimate(self) -> tuple[float, float]:
        # T's rows 2..4 are unit rows, so zr is [w2, ms, mL] itself.
        return float(self._zr[0]), float(self._zr[1])
