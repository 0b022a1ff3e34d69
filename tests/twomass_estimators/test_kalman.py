"""Kalman filter: convergence, white innovations, SPD covariance, NaN handling, registry."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are
from scipy.stats import chi2

from tests.twomass_estimators.test_observer_model import closed_loop, steps
from twomass_common.errors import ConfigError
from twomass_common.scenarios import Scenario, Signal
from twomass_estimators import registry
from twomass_estimators.base import Estimator, run_open_loop
from twomass_estimators.observers.kalman import KalmanEstimator
from twomass_estimators.observers.register import kalman_config
from twomass_plant.params import preset


def _loaded_run() -> tuple[np.ndarray, np.ndarray]:
    """Ideal plant, reference and load steps in both directions, 1.5 s."""
    scen = Scenario("loads", 1.5, Signal(((0.0, 0.0), (0.05, 0.5), (0.8, -0.4))),
                    Signal(((0.0, 0.0), (0.4, 0.5), (1.1, -0.3))))
    return closed_loop(preset("ideal"), scen)


def _filter_states(est: KalmanEstimator, meas: np.ndarray) -> np.ndarray:
    """Run the filter over measured rows and return its estimate [w1, w2, ms, mL] per row."""
    out = np.empty((meas.shape[0], 4))
    for k in range(meas.shape[0]):
        est.step(float(meas[k, 0]), float(meas[k, 2]))
        out[k] = est.x
    return out


def test_kalman_is_an_estimator_registered_under_its_name() -> None:
    """``kalman`` is in the registry, follows the protocol and is not a network."""
    est = registry.create("kalman", preset="rig")
    assert isinstance(est, Estimator)
    assert est.name == "kalman"
    assert est.connections is None


def test_filter_converges_to_the_true_state_from_a_wrong_start() -> None:
    """Ideal preset: started 0.3-0.5 p.u. off, the filter reaches the true state in 0.3 s."""
    meas, state = _loaded_run()
    truth = np.column_stack([state[:, 0], state[:, 1], state[:, 2], state[:, 5]])
    est = KalmanEstimator(kalman_config("ideal", r=1e-8))
    est.reset()
    est.set_state(np.array([0.3, -0.4, 0.5, -0.5]))
    xs = _filter_states(est, meas)
    err = np.abs(xs - truth)
    assert err[0, 1:].max() > 0.3  # it really started wrong
    t = np.arange(meas.shape[0]) * 0.001  # s
    late = t > 0.3
    # The load steps (0.4 s, 1.1 s) are the only unmodelled input: away from them the
    # error is tiny, and even across them w2 and ms stay close.
    steady = late & (np.abs(t - 0.4) > 0.1) & (np.abs(t - 1.1) > 0.1)
    assert err[steady, 1].max() < 1e-3  # w2, p.u.
    assert err[steady, 2].max() < 1e-3  # ms, p.u.
    assert err[steady, 3].max() < 5e-3  # mL, p.u.
    assert err[late, 1:3].max() < 0.05


def test_innovations_are_white_when_the_noise_model_is_right() -> None:
    """Ideal plant, torque noise 0.002 and white w1 noise 0.001 p.u., Q and R matched.

    Test: over 2700 samples after a 0.3 s transient, the normalised innovation
    autocorrelation at lags 1..20 stays inside +-1.96/sqrt(N) at 19 lags of 20 or more,
    the Ljung-Box statistic over those lags has p > 0.01, and the mean of the
    normalised innovation squared y^2/S is within its 99 % chi-square band.
    """
    sigma_me, sigma_w1 = 0.002, 0.001
    plant = dataclasses.replace(preset("ideal"), me_noise=sigma_me, seed=5)
    meas, _ = closed_loop(plant, steps(3.0, ((0.0, 0.0), (0.1, 0.3), (1.5, -0.3))))
    meas = meas.copy()
    meas[:, 0] += np.random.default_rng(9).standard_normal(meas.shape[0]) * sigma_w1
    est = KalmanEstimator(kalman_config("ideal", r=sigma_w1**2, q_mL=1e-14))
    # The torque noise enters through Bd: Q = Bd Bd^T sigma^2 (full, not diagonal).
    est.kf.Q = est.model.Bd @ est.model.Bd.T * sigma_me**2 + np.eye(4) * 1e-16
    est.reset()
    nu = np.empty(meas.shape[0])
    s = np.empty(meas.shape[0])
    for k in range(meas.shape[0]):
        est.step(float(meas[k, 0]), float(meas[k, 2]))
        nu[k] = est.kf.y[0, 0]
        s[k] = est.kf.S[0, 0]
    nu, s = nu[300:], s[300:]
    n = nu.size
    e = nu / np.sqrt(s)
    e = e - e.mean()
    r = np.array([np.dot(e[:-j], e[j:]) for j in range(1, 21)]) / np.dot(e, e)
    assert np.sum(np.abs(r) < 1.96 / math.sqrt(n)) >= 19
    q_lb = n * (n + 2) * np.sum(r**2 / (n - np.arange(1, 21)))
    assert chi2.sf(q_lb, 20) > 0.01
    nis = float(np.mean(nu**2 / s))
    lo, hi = chi2.ppf([0.005, 0.995], n) / n
    assert lo < nis < hi


def test_covariance_stays_spd_and_reaches_the_riccati_solution() -> None:
    """Rig preset, 25 000 samples: P symmetric and positive definite, ends at the DARE's P."""
    meas, _ = closed_loop(preset("rig"), steps(5.0, ((0.0, 0.0), (0.1, 0.6), (2.5, -0.6)),
                                               ((0.0, 0.0), (1.0, 0.5), (4.0, -0.5))))
    meas = np.tile(meas, (5, 1))
    est = registry.create("kalman", preset="rig")
    assert isinstance(est, KalmanEstimator)
    est.reset()
    worst_eig = math.inf
    for k in range(meas.shape[0]):
        est.step(float(meas[k, 0]), float(meas[k, 2]))
        if k % 500 == 0:
            P = est.P
            assert np.array_equal(P, P.T)
            worst_eig = min(worst_eig, float(np.linalg.eigvalsh(P).min()))
    assert worst_eig > 0.0
    kf = est.kf
    Pp = solve_discrete_are(kf.F.T, kf.H.T, kf.Q, kf.R)  # prior covariance
    S = kf.H @ Pp @ kf.H.T + kf.R
    P_post = Pp - Pp @ kf.H.T @ np.linalg.inv(S) @ kf.H @ Pp
    assert np.allclose(est.P, P_post, rtol=1e-6, atol=1e-15)


def test_nan_input_is_rejected_counted_and_does_not_corrupt_the_state() -> None:
    """NaN in w1 or me: finite estimates, one count per bad sample, back on track after."""
    meas, _ = _loaded_run()
    w1, me = meas[:, 0].copy(), meas[:, 2].copy()
    ref = KalmanEstimator(kalman_config("ideal", r=1e-8))
    w2_ref, ms_ref = run_open_loop(ref, w1, me)
    w1[500:520] = np.nan
    me[700:705] = np.nan
    me[900] = np.inf
    w1[900] = np.nan  # both bad in one sample: counted once
    est = KalmanEstimator(kalman_config("ideal", r=1e-8))
    w2_hat, ms_hat = run_open_loop(est, w1, me)
    assert est.rejected == 20 + 5 + 1
    assert np.all(np.isfinite(w2_hat)) and np.all(np.isfinite(ms_hat))
    assert np.all(np.isfinite(est.P)) and np.all(np.isfinite(est.x))
    # While w1 is missing the filter predicts: it drifts a little but does not jump.
    assert np.abs(w2_hat[500:520] - w2_ref[500:520]).max() < 0.02
    assert np.abs(w2_hat[1100:] - w2_ref[1100:]).max() < 1e-4
    assert np.abs(ms_hat[1100:] - ms_ref[1100:]).max() < 1e-4
    est.reset()
    assert est.rejected == 0


def test_options_and_parameter_file_override_the_tuned_defaults(tmp_path: Path) -> None:
    """Options set config fields; a YAML file works as ``model``; bad values are ConfigErrors."""
    est = registry.create("kalman", preset="clean", q_mL=1e-3)
    assert isinstance(est, KalmanEstimator)
    assert est.cfg.q_mL == 1e-3
    assert est.cfg.mean_speed is False  # clean: ideal speed sensor
    assert registry.create("kalman", preset="rig").cfg.mean_speed is True  # type: ignore[attr-defined]
    f = tmp_path / "kf.yaml"
    f.write_text("r: 1.0e-6\ndiscretisation: euler\n")
    est = registry.create("kalman", preset="rig", model=str(f))
    assert isinstance(est, KalmanEstimator)
    assert (est.cfg.r, est.cfg.discretisation) == (1e-6, "euler")
    with pytest.raises(ConfigError, match=r"kalman\.q_w3"):
        registry.create("kalman", q_w3=1.0)
    with pytest.raises(ConfigError, match=r"kalman\.r"):
        registry.create("kalman", r=0.0)
    with pytest.raises(ConfigError, match=r"kalman\.discretisation"):
        registry.create("kalman", discretisation="bilinear")


def test_simulate_runs_both_observers_in_the_loop_as_offline(tmp_path: Path) -> None:
    """``twomass simulate --estimators kalman,luenberger``: recorded estimates = offline replay."""
    from tests.conftest import run_cli
    from twomass_bags.bagio import read_run, sample_table

    bag = tmp_path / "run"
    run_cli("simulate", "--scenario", "step", "--plant", "rig", "--estimators",
            "kalman,luenberger", "--out", str(bag), check=True)
    run = read_run(bag)
    assert sorted(run.estimators) == ["kalman", "luenberger"]
    table = sample_table(run)
    for name in ("kalman", "luenberger"):
        w2_hat, ms_hat = run_open_loop(registry.create(name, preset="rig"),
                                       table["w1_meas"], table["me_meas"])
        assert np.allclose(table[f"{name}.w2"], w2_hat, atol=1e-12)
        assert np.allclose(table[f"{name}.ms"], ms_hat, atol=1e-12)
        assert np.mean(np.abs(table["ms"] - ms_hat)) < 0.02  # p.u.


def test_bench_estimators_writes_the_per_sample_times(tmp_path: Path) -> None:
    """``twomass bench estimators --json``: one us_per_sample per estimator, kalman ratio 1."""
    import json

    from tests.conftest import run_cli

    out = tmp_path / "bench.json"
    proc = run_cli("bench", "estimators", "--estimators", "kalman,luenberger",
                   "--samples", "300", "--repeats", "1", "--json", str(out), check=True)
    data = json.loads(out.read_text())
    assert sorted(data) == ["kalman", "luenberger"]
    assert all(v["us_per_sample"] > 0 for v in data.values())
    assert "kalman/this" in proc.stdout
    bad = run_cli("bench", "estimators", "--estimators", "nope", "--samples", "300")
    assert bad.returncode == 2 and "unknown estimator 'nope'" in bad.stderr


def test_bridge_predicts_through_a_gap_and_stays_valid() -> None:
    """A bridged gap is n predictions at the next sample; a torque the same after the gap
    as before it was held all along. The estimate stays valid."""
    from twomass_estimators.observers.kalman import KalmanEstimator as _K

    a, b = _K(), _K()
    for e in (a, b):
        e.step(0.1, 0.05)
    me = b._me_prev
    x = b.x.copy()
    assert b.bridge(5) and b.valid
    assert (b.x == x).all()  # nothing predicted before the sample after the gap
    for _ in range(5):
        a._predict(me - a.friction(float(a.x[0])))
    a.step(0.1, me)
    b.step(0.1, me)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-15)
    assert b.valid


def test_bridge_takes_the_torque_loop_to_the_held_command() -> None:
    """The torques of the missed periods follow a first-order loop (Tm) from the torque
    before the gap to the command that ends at the torque measured after it."""
    import math

    from twomass_estimators.observers.kalman import KalmanEstimator as _K

    e = _K()
    e.step(0.0, 0.0)
    seen: list[float] = []
    e._predict = lambda u: seen.append(u)  # type: ignore[method-assign]
    n, me_ref = 4, 0.8
    a = math.exp(-e.Ts / e.Tm)
    e.bridge(n)
    e._predict_gap(n, me_ref * (1 - a ** (n + 1)))
    me = [me_ref * (1 - a ** i) for i in range(n + 1)]
    want = [e.a0 * me[i] + e.a1 * me[i - 1] - e.friction(0.0) for i in range(1, n + 1)]
    np.testing.assert_allclose(seen, want, rtol=1e-12, atol=1e-15)


def test_gap_past_the_bound_restarts_not_valid_until_settled() -> None:
    """Past max_gap the filter re-starts from the next sample, not valid for ``settle``."""
    from twomass_estimators.observers.kalman import KalmanEstimator as _K

    e = _K()
    e.step(0.1, 0.05)
    assert not e.bridge(e.max_gap + 1) and not e.valid
    for _ in range(e.settle):
        e.step(0.2, 0.05)
    assert e.valid
