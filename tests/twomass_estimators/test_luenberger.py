"""Luenberger observer: placed poles, the error's decay rate, NaN handling, bad poles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.twomass_estimators.test_observer_model import closed_loop, steps
from twomass_common.errors import ConfigError
from twomass_estimators import registry
from twomass_estimators.base import Estimator, run_open_loop
from twomass_estimators.observers.luenberger import LuenbergerEstimator
from twomass_estimators.observers.register import luenberger_config
from twomass_plant.params import preset

POLES = {"p1": -30.0, "p2": -80.0, "p3": -120.0, "p4": -160.0}  # 1/s


def test_luenberger_is_an_estimator_registered_under_its_name() -> None:
    """``luenberger`` is in the registry and follows the protocol."""
    est = registry.create("luenberger", preset="rig")
    assert isinstance(est, Estimator)
    assert (est.name, est.connections) == ("luenberger", None)


@pytest.mark.parametrize("preset_name", ["ideal", "rig"])
def test_error_matrix_has_the_placed_poles(preset_name: str) -> None:
    """eig((I - L H) Ad) = exp(p Ts) for point (ideal) and mean-speed (rig) measurement."""
    est = LuenbergerEstimator(luenberger_config(preset_name, **POLES))
    got = np.sort(np.linalg.eigvals(est.error_matrix).real)
    want = np.sort(np.exp(np.array(list(POLES.values())) * 0.001))
    assert np.allclose(got, want, atol=1e-9)


def test_error_decays_at_the_placed_poles_rate() -> None:
    """Ideal preset, wrong start: e(k) = Phi^k e(0), and ln|e| falls at the slowest pole."""
    meas, state = closed_loop(preset("ideal"), steps(0.5, ((0.0, 0.0), (0.02, 0.4))))
    truth = np.column_stack([state[:, 0], state[:, 1], state[:, 2], state[:, 5]])
    est = LuenbergerEstimator(luenberger_config("ideal", **POLES))
    est.reset()
    x0 = np.array([0.2, -0.3, 0.4, 0.3])
    est.set_state(x0)
    n = meas.shape[0]
    err = np.empty((n, 4))
    for k in range(n):
        est.step(float(meas[k, 0]), float(meas[k, 2]))
        err[k] = est.x - truth[k]
    # Sample 0 already applies one error step to the start error (x(-1) = x0).
    Phi = est.error_matrix
    e = x0 - truth[0]
    for k in range(n):
        e = Phi @ e
        assert np.allclose(err[k], e, atol=1e-7), k
    t = np.arange(n) * 0.001
    window = (t > 0.15) & (t < 0.35)  # the -30 1/s mode dominates; still far above 1e-7
    norm = np.linalg.norm(err, axis=1)
    slope = np.polyfit(t[window], np.log(norm[window]), 1)[0]
    assert slope == pytest.approx(POLES["p1"], rel=0.05)
    assert norm[0] > 0.3 and norm[-1] < 1e-4


def test_nan_input_is_rejected_and_counted() -> None:
    """NaN w1 or me never reaches the state; each bad sample counts once."""
    meas, _ = closed_loop(preset("ideal"), steps(0.6, ((0.0, 0.0), (0.02, 0.4))))
    w1, me = meas[:, 0].copy(), meas[:, 2].copy()
    w1[100:110] = np.nan
    me[200] = np.nan
    est = registry.create("luenberger", preset="ideal")
    w2_hat, ms_hat = run_open_loop(est, w1, me)
    assert est.rejected == 11  # type: ignore[attr-defined]
    assert np.all(np.isfinite(w2_hat)) and np.all(np.isfinite(ms_hat))
    w2_ok, _ = run_open_loop(registry.create("luenberger", preset="ideal"),
                             meas[:, 0], meas[:, 2])
    assert abs(w2_hat[-1] - w2_ok[-1]) < 1e-6


@pytest.mark.parametrize("poles, match", [
    ({"p1": -50.0, "p2": -50.0}, "distinct"),
    ({"p1": 10.0}, "luenberger.p1"),
    ({"p1": math.nan}, "NaN"),
])
def test_bad_poles_are_config_errors(poles: dict[str, float], match: str) -> None:
    """Repeated, unstable or NaN poles are one ConfigError naming the problem."""
    with pytest.raises(ConfigError, match=match):
        registry.create("luenberger", **poles)
