"""kalman_adaptive: the EKF over [w1, w2, ms, mL, T2_model / T2] finds a changed T2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twomass_common.errors import ConfigError
from twomass_estimators import registry
from twomass_estimators.base import run_open_loop
from twomass_estimators.observers.kalman import KalmanConfig, KalmanEstimator
from twomass_estimators.observers.kalman_adaptive import (
    KalmanAdaptiveConfig,
    KalmanAdaptiveEstimator,
)
from twomass_estimators.observers.model import discretise

T2_MODEL = 0.203  # s, the filter's model (the rig's nominal load)


def simulate(T2: float, seconds: float = 6.0, seed: int = 0) -> tuple[np.ndarray, ...]:
    """The linear two-mass model with load time constant T2 under a square-wave torque.

    Returns measured w1 (mean speed over the period plus white noise), me, true w2, ms.
    """
    cfg = KalmanAdaptiveConfig()
    m = discretise(cfg.T1, T2, cfg.Tc, cfg.Ts, mean_speed=True)
    n = int(round(seconds / cfg.Ts))
    t = np.arange(n) * cfg.Ts
    me = np.where(np.sin(2 * math.pi * 2.0 * t) >= 0, 0.5, -0.5)  # +-0.5 p.u., 2 Hz
    me[0] = 0.0
    rng = np.random.default_rng(seed)
    x = np.zeros(4)
    w1, w2, ms = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        x = m.Ad @ x + m.Bd[:, 0] * me[k]
        w1[k] = float(m.H[0] @ x) + m.D * me[k] + rng.normal(0.0, math.sqrt(cfg.r))
        w2[k], ms[k] = x[1], x[2]
    return w1, me, w2, ms


def linear_filter() -> KalmanAdaptiveEstimator:
    """The filter on the purely linear model the simulation runs (no friction, ideal torque)."""
    return KalmanAdaptiveEstimator(KalmanAdaptiveConfig(T2=T2_MODEL, Tm=0.0, mf1_c=0.0,
                                                        mf1_v=0.0))


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_t2_estimate_converges_towards_a_changed_t2(factor: float) -> None:
    """With T2 halved or doubled, T2_hat moves from the model's T2 to within 10 % of it."""
    w1, me, w2, _ = simulate(T2_MODEL * factor)
    est = linear_filter()
    assert est.T2_hat == pytest.approx(T2_MODEL)
    trace = []
    w2_hat = np.empty(w1.size)
    for k in range(w1.size):
        w2_hat[k], _ = est.step(float(w1[k]), float(me[k]))
        trace.append(est.T2_hat)
    assert abs(est.T2_hat / (T2_MODEL * factor) - 1.0) < 0.1, est.T2_hat
    # Towards it, not past it and back: after the first second it stays nearer the truth.
    half = len(trace) // 2
    assert abs(trace[half] - T2_MODEL * factor) < abs(T2_MODEL - T2_MODEL * factor) / 2
    # Knowing T2 pays: over the last 2 s its w2 error is well below the nominal filter's.
    nominal = KalmanEstimator(KalmanConfig(T2=T2_MODEL, Tm=0.0, mf1_c=0.0, mf1_v=0.0))
    w2_nom, _ = run_open_loop(nominal, w1, me)
    err = np.mean(np.abs(w2_hat[-2000:] - w2[-2000:]))
    assert err < 0.7 * np.mean(np.abs(w2_nom[-2000:] - w2[-2000:]))


def test_nominal_plant_keeps_the_model_t2() -> None:
    """On the model's own plant T2_hat stays within 5 % of the model's T2; P stays symmetric."""
    w1, me, _, _ = simulate(T2_MODEL, seconds=4.0, seed=1)
    est = linear_filter()
    for k in range(w1.size):
        est.step(float(w1[k]), float(me[k]))
    assert abs(est.T2_hat / T2_MODEL - 1.0) < 0.05
    assert np.allclose(est.P, est.P.T)
    assert np.all(np.linalg.eigvalsh(est.P) > 0)


def test_registered_with_a_typed_config_and_bad_ranges_refused() -> None:
    """kalman_adaptive is an entry point with a typed config; T2_min >= 1 is one ConfigError."""
    assert "kalman_adaptive" in registry.available()
    cfg = registry.config_of("kalman_adaptive", preset="rig")
    assert isinstance(cfg, KalmanAdaptiveConfig) and cfg.q_g > 0 and cfg.T2 == T2_MODEL
    est = registry.create("kalman_adaptive", preset="rig", q_g=1e-6)
    assert est.name == "kalman_adaptive"
    assert all(math.isfinite(v) for v in est.step(0.01, 0.1))
    with pytest.raises(ConfigError, match="T2_min"):
        registry.create("kalman_adaptive", preset="rig", T2_min=1.5)
    # A non-finite measurement is predicted only and never reaches the state.
    est.reset()
    w2, ms = est.step(float("nan"), 0.2)
    assert math.isfinite(w2) and math.isfinite(ms) and est.rejected == 1
