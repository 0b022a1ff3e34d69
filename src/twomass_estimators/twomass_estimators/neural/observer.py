"""The cheap observer the ``observer`` input design runs: a steady-state Kalman filter.

``kalman`` (observers/kalman.py) updates its covariance every sample; started at the
steady-state covariance, its gain hardly moves, so the same filter with the constant
steady-state gain K (the discrete Riccati equation's) is a linear recursion in its
state, the last measured torque and the inputs. The input design ``observer`` stacks
that recursion with the Laguerre filter banks into one matrix product per sample, and
the network (eq. 11) reads the observer's estimate [w1, w2, ms, mL] beside the Laguerre
states: it corrects a model-based estimate instead of building one from nothing.

One sample, as ``LinearObserver.step`` with filterpy's predict and update::

    u(k)  = a0 me(k) + a1 me(k-1) - mf1(w1_hat(k-1))     mean torque, less motor friction
    x-    = Ad x(k-1) + Bd u(k)                           (eqs. 1-3, sampled)
    x(k)  = x- + K (w1(k) - D u(k) - H x-)                (correction by the encoder speed)

so x(k) = Aoo x(k-1) + bu u(k) + K w1(k) with Aoo = (I - K H) Ad, bu = (I - K H) Bd - K D.
Numpy and scipy only; the settings live in the model file (``ObserverSpec.to_dict``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from scipy.linalg import solve_discrete_are

from twomass_common.errors import ModelFileError
from twomass_common.loading import shorten

__all__ = ["ObserverMatrices", "ObserverSpec"]


@dataclass(frozen=True)
class ObserverMatrices:
    """x(k) = Aoo x(k-1) + bu (a0 me(k) + a1 me(k-1) - friction) + K w1(k)."""

    Aoo: np.ndarray  # [4, 4]
    bu: np.ndarray  # [4]
    K: np.ndarray  # [4]
    a0: float
    a1: float


@dataclass(frozen=True)
class ObserverSpec:
    """Model and noise settings of the observer (``KalmanConfig``'s fields of that name)."""

    T1: float = 0.203  # s
    T2: float = 0.203  # s
    Tc: float = 0.0026  # s
    Ts: float = 0.001  # s
    Tm: float = 0.0005  # s
    mean_speed: bool = True
    mf1_c: float = 0.02  # p.u.
    mf1_v: float = 0.01  # p.u.
    w_stick: float = 0.002  # p.u.
    q_w1: float = 1e-10  # p.u.^2 per sample
    q_w2: float = 2e-7
    q_ms: float = 1e-9
    q_mL: float = 2e-4
    r: float = 0.0011494 ** 2 / 6.0  # p.u.^2: kalman's (one encoder count, triangular)
    # One filter per factor, each with the load inertia T2 x factor in its model: a bank
    # whose estimates bracket a load that is not the nominal one (the network blends them).
    T2_factors: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        """Refuse settings no filter can be built from."""
        fs = self.T2_factors
        if not isinstance(fs, tuple) or not fs or len(fs) > 8 or any(
                isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f)
                or f <= 0 for f in fs):
            raise ModelFileError(f"observer.T2_factors = {shorten(fs)}: expected 1 to 8 "
                                 "numbers > 0")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("mean_speed", "T2_factors"):
                continue
            if not math.isfinite(v) or v < 0.0:
                raise ModelFileError(f"observer.{f.name} = {v!r}: expected a finite number "
                                     ">= 0")
        for name in ("T1", "T2", "Tc", "Ts", "w_stick", "r"):
            if getattr(self, name) <= 0.0:
                raise ModelFileError(f"observer.{name} = {getattr(self, name)!r}: expected "
                                     "> 0")

    @classmethod
    def for_preset(cls, preset: str = "rig",
                   T2_factors: tuple[float, ...] = (1.0,)) -> ObserverSpec:
        """The settings of ``kalman`` as tuned for the plant preset ``preset``."""
        from twomass_estimators.observers.register import kalman_config

        cfg = kalman_config(preset)
        return cls(**{f.name: getattr(cfg, f.name) for f in fields(cls)
                      if f.name != "T2_factors"}, T2_factors=tuple(T2_factors))

    @property
    def n_filters(self) -> int:
        """Filters in the bank (one per T2 factor)."""
        return len(self.T2_factors)

    def to_dict(self) -> dict[str, Any]:
        """Plain form kept in the model file's ``inputs.observer``."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["T2_factors"] = list(self.T2_factors)
        return out

    @classmethod
    def from_dict(cls, data: Any, where: str) -> ObserverSpec:
        """Rebuild from a model file's ``inputs.observer``; one line if anything is off."""
        names = [f.name for f in fields(cls)]
        if not isinstance(data, Mapping) or set(data) != set(names):
            raise ModelFileError(f"{where}: inputs.observer must be a mapping of exactly "
                                 f"{', '.join(names)}")
        vals: dict[str, Any] = {}
        for n in names:
            v = data[n]
            if n == "T2_factors":
                if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(
                        x, (int, float)) for x in v):
                    raise ModelFileError(f"{where}: inputs.observer.T2_factors = "
                                         f"{shorten(v)}: expected a list of numbers")
                vals[n] = tuple(float(x) for x in v)
                continue
            if n == "mean_speed":
                if not isinstance(v, bool):
                    raise ModelFileError(f"{where}: inputs.observer.mean_speed = "
                                         f"{shorten(v)}: expected true or false")
            elif isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ModelFileError(f"{where}: inputs.observer.{n} = {shorten(v)}: "
                                     "expected a number")
            vals[n] = v if n == "mean_speed" else float(v)
        try:
            return cls(**vals)
        except ModelFileError as exc:
            raise ModelFileError(f"{where}: {exc}") from None

    def friction(self, w1: float) -> float:
        """Motor friction at w1 [p.u.], as ``LinearObserver.friction`` compensates it."""
        return self.mf1_c * math.tanh(w1 / self.w_stick) + self.mf1_v * w1

    def matrices(self) -> list[ObserverMatrices]:
        """The constant-gain recursion of each filter of the bank (module docstring)."""
        return [self._matrices(self.T2 * f) for f in self.T2_factors]

    def _matrices(self, T2: float) -> ObserverMatrices:
        from twomass_estimators.observers.model import discretise, input_weights

        m = discretise(self.T1, T2, self.Tc, self.Ts, method="zoh",
                       mean_speed=self.mean_speed)
        Q = np.diag([self.q_w1, self.q_w2, self.q_ms, self.q_mL])
        R = np.array([[self.r]])
        try:
            Pp = solve_discrete_are(m.Ad.T, m.H.T, Q, R)  # a-priori steady state
        except (np.linalg.LinAlgError, ValueError):
            raise ModelFileError("observer: the Riccati equation of these settings has no "
                                 "solution (expected the settings of a working kalman)"
                                 ) from None
        K = (Pp @ m.H.T / float((m.H @ Pp @ m.H.T + R)[0, 0]))[:, 0]
        IKH = np.eye(4) - np.outer(K, m.H[0])
        a0, a1 = input_weights(self.Tm, self.Ts)
        return ObserverMatrices(IKH @ m.Ad, IKH @ m.Bd[:, 0] - K * m.D, K, a0, a1)
