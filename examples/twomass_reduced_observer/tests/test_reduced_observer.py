"""The reduced-order observer: placed poles, error decay, NaN input, eq. 12 on ``testing``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from twomass_reduced_observer.observer import ReducedObserver
from twomass_reduced_observer.register import (
    REDUCED_OBSERVER,
    reduced_observer,
    reduced_observer_config,
)

from twomass_common.errors import ConfigError
from twomass_common.scenarios import Scenario, Signal
from twomass_control.controller import ControllerParams, SpeedController
from twomass_estimators.base import Estimator, run_open_loop
from twomass_estimators.evaluation.metrics import eq12
from twomass_plant.params import PlantParams, preset
from twomass_plant.plant import Plant
from twomass_sim.loop import run_loop
from twomass_sim.runconfig import resolve
from twomass_sim.simulate import run

POLES = {"p1": -30.0, "p2": -80.0, "p3": -120.0}  # 1/s


def closed_loop(plant: PlantParams, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Run the loop with true feedback; return measured [w1, w2, me] and true state rows."""
    w_ref, mLa, mLp = scenario.samples(plant.Ts)
    res = run_loop(Plant(plant), SpeedController(ControllerParams()), w_ref, mLa, mLp,
                   feedback="true", estimators=[])
    assert res.n == w_ref.size, res.error
    return res.meas, res.state


def steps() -> Scenario:
    """Half a second with a speed step at 20 ms and no load (mL stays the model's constant)."""
    return Scenario("test", 0.5, Signal(((0.0, 0.0), (0.02, 0.4))), Signal(((0.0, 0.0),)))


def test_entry_builds_an_estimator_with_a_typed_config() -> None:
    """The entry's factory makes an Estimator named like its entry point; config has the poles."""
    est = REDUCED_OBSERVER.factory(preset="rig", model=None)
    assert isinstance(est, Estimator)
    assert (est.name, est.connections) == ("reduced_observer", None)
    assert REDUCED_OBSERVER.config is not None
    cfg = REDUCED_OBSERVER.config(preset="clean", model=None)
    assert cfg.poles == (-150.0, -1500.0, -5000.0) and cfg.Ts == preset("clean").Ts
    assert not cfg.mean_speed  # clean: an exact speed sensor


@pytest.mark.parametrize("preset_name", ["ideal", "rig"])
def test_error_matrix_has_the_placed_poles(preset_name: str) -> None:
    """eig(F22 - L F12) = exp(p Ts) for point (ideal) and period-mean (rig) speed."""
    est = ReducedObserver(reduced_observer_config(preset=preset_name, **POLES))
    got = np.sort(np.linalg.eigvals(est.error_matrix).real)
    want = np.sort(np.exp(np.array(list(POLES.values())) * preset(preset_name).Ts))
    assert np.allclose(got, want, atol=1e-9)
    assert np.allclose(np.linalg.eigvals(est.error_matrix).imag, 0.0, atol=1e-9)


def test_repeated_poles_are_placed_too() -> None:
    """Ackermann's formula places a triple pole (the characteristic polynomial is (z - z0)^3)."""
    est = ReducedObserver(reduced_observer_config(preset="rig", p1=-90.0, p2=-90.0, p3=-90.0))
    coeffs = np.poly(est.error_matrix)
    assert np.allclose(coeffs, np.poly([math.exp(-0.09)] * 3), atol=1e-10)


def test_error_decays_as_the_placed_error_matrix_says() -> None:
    """Ideal preset, wrong start: the error of [w2, ms, mL] is Phi^k e(0), w1 is exact."""
    meas, state = closed_loop(preset("ideal"), steps())
    truth = np.column_stack([state[:, 0], state[:, 1], state[:, 2], state[:, 5]])
    est = ReducedObserver(reduced_observer_config(preset="ideal", **POLES))
    est.reset()
    x0 = np.array([0.0, -0.3, 0.4, 0.3])
    est.set_state(x0)
    n = meas.shape[0]
    err = np.empty((n, 3))
    for k in range(n):
        w2_hat, ms_hat = est.step(float(meas[k, 0]), float(meas[k, 2]))
        assert (w2_hat, ms_hat) == (est.x[1], est.x[2])
        assert est.x[0] == pytest.approx(truth[k, 0], abs=1e-9)  # measured, not estimated
        err[k] = est.x[1:] - truth[k, 1:]
    Phi = est.error_matrix
    e = x0[1:]  # the plant starts at rest, so the error of x(-1) is the start itself
    for k in range(n):
        e = Phi @ e
        assert np.allclose(err[k], e, atol=1e-7), k
    t = np.arange(n) * 0.001
    window = (t > 0.15) & (t < 0.35)  # the -30 1/s mode dominates
    slope = np.polyfit(t[window], np.log(np.linalg.norm(err[window], axis=1)), 1)[0]
    assert slope == pytest.approx(POLES["p1"], rel=0.05)


def test_nan_input_is_rejected_and_counted() -> None:
    """A NaN w1 or me never reaches the state; each bad sample counts once."""
    meas, _ = closed_loop(preset("ideal"), steps())
    w1, me = meas[:, 0].copy(), meas[:, 2].copy()
    w1[100:110] = np.nan
    me[200] = np.nan
    est = reduced_observer(preset="ideal")
    w2_hat, ms_hat = run_open_loop(est, w1, me)
    assert est.rejected == 11
    assert np.all(np.isfinite(w2_hat)) and np.all(np.isfinite(ms_hat))
    w2_ok, _ = run_open_loop(reduced_observer(preset="ideal"), meas[:, 0], meas[:, 2])
    assert abs(w2_hat[-1] - w2_ok[-1]) < 1e-6


@pytest.mark.parametrize("options, match", [
    ({"p1": 5.0}, "reduced_observer.p1"),
    ({"p2": float("nan")}, "reduced_observer.p2"),
    ({"p3": 0.0}, "'reduced_observer.p3' = 0.0 1/s: expected < 0"),
    ({"p4": -10.0}, "unknown parameter 'reduced_observer.p4'"),
    ({"Tc": 0.0}, "reduced_observer.Tc"),
])
def test_bad_options_are_one_config_error(options: dict[str, float], match: str) -> None:
    """Unstable, NaN, zero or unknown settings are a ConfigError naming the field."""
    with pytest.raises(ConfigError, match=match):
        reduced_observer(preset="rig", **options)


@pytest.mark.parametrize("plant, w2_max, ms_max", [("clean", 0.03, 0.01), ("rig", 0.6, 2.5)])
def test_eq12_errors_on_the_testing_run(plant: str, w2_max: float, ms_max: float) -> None:
    """``testing`` with true feedback, replayed open loop: eq. 12 below the stated figure.

    Measured: clean 0.0205 % (w2), 0.0042 % (ms), equal to the Kalman filter's; rig 0.39 %
    and 1.83 %, where the quantised encoder speed enters the estimate unfiltered.
    """
    res = run(resolve(scenario="testing", plant=plant)).result
    w2_hat, ms_hat = run_open_loop(reduced_observer(preset=plant), res.meas[:, 0],
                                   res.meas[:, 2])
    assert eq12(res.state[:, 1], w2_hat)["eq12_percent"] < w2_max
    assert eq12(res.state[:, 2], ms_hat)["eq12_percent"] < ms_max
