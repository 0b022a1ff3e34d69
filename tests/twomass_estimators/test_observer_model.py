"""The observers' linear model: continuous form, ZOH against the plant, mean speed, inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete

from twomass_common.errors import ConfigError
from twomass_common.scenarios import Scenario, Signal
from twomass_control.controller import ControllerParams, SpeedController
from twomass_estimators.observers.model import continuous, discretise, input_weights
from twomass_plant.params import PlantParams, preset
from twomass_plant.plant import Plant

T1, T2, Tc, Ts = 0.203, 0.203, 0.0026, 0.001


def closed_loop(plant: PlantParams, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Run the loop with true feedback; return measured [w1, w2, me] and true state rows."""
    from twomass_sim.loop import run_loop

    w_ref, mLa, mLp = scenario.samples(plant.Ts)
    res = run_loop(Plant(plant), SpeedController(ControllerParams()), w_ref, mLa, mLp,
                   feedback="true", estimators=[])
    assert res.n == w_ref.size, res.error
    return res.meas, res.state


def steps(duration: float, w_pts: tuple[tuple[float, float], ...],
          mL_pts: tuple[tuple[float, float], ...] = ((0.0, 0.0),)) -> Scenario:
    """A scenario of held reference and load steps."""
    return Scenario("test", duration, Signal(w_pts), Signal(mL_pts))


def test_continuous_model_has_the_rigs_resonance_and_two_integrators() -> None:
    """A has a double zero eigenvalue (rigid motion, mL) and +-j sqrt((T1+T2)/(T1 T2 Tc))."""
    A, _, _ = continuous(T1, T2, Tc)
    lam = np.sort_complex(np.linalg.eigvals(A))
    wr = math.sqrt((T1 + T2) / (T1 * T2 * Tc))
    assert np.allclose(np.abs(lam.real), 0.0, atol=1e-9)
    assert np.allclose(sorted(np.abs(lam.imag)), [0.0, 0.0, wr, wr], atol=1e-6)


def test_zoh_matches_scipy_and_euler_differs_at_second_order() -> None:
    """The ZOH pair equals scipy's cont2discrete; Euler's Ad differs by about A^2 Ts^2 / 2."""
    A, B, C = continuous(T1, T2, Tc)
    Ad, Bd, *_ = cont2discrete((A, B, C, np.zeros((1, 1))), Ts, method="zoh")
    m = discretise(T1, T2, Tc, Ts)
    assert np.allclose(m.Ad, Ad, atol=1e-13)
    assert np.allclose(m.Bd, Bd, atol=1e-15)
    e = discretise(T1, T2, Tc, Ts, method="euler")
    assert np.allclose(e.Ad - m.Ad, -A @ A * Ts**2 / 2, atol=np.abs(A @ A @ A).max() * Ts**3)


def test_zoh_model_reproduces_the_ideal_plant_sample_by_sample() -> None:
    """Open loop on the ideal preset: x(k) = Ad x(k-1) + Bd me(k) tracks the RK4 plant."""
    p = preset("ideal")
    plant = Plant(p)
    m = discretise(p.T1, p.T2, p.Tc, p.Ts)
    rng = np.random.default_rng(3)
    me_ref = np.repeat(rng.uniform(-1.0, 1.0, 20), 25)
    mL = 0.3
    x = np.array([0.0, 0.0, 0.0, mL])
    worst = 0.0
    for k in range(me_ref.size):
        plant.outputs(mL, 0.0)
        if k > 0:  # me(k): the torque that drove the plant from sample k-1 into k
            x = m.Ad @ x + m.Bd[:, 0] * plant.meas[2]
        worst = max(worst, float(np.abs(x[:3] - plant.state[:3]).max()))
        plant.advance(float(me_ref[k]), mL, 0.0)
    assert worst < 1e-8


def test_mean_speed_output_is_the_period_mean_of_w1() -> None:
    """H x(k) + D u equals the mean of w1 over (t_k-1, t_k), integrated finely."""
    A, B, _ = continuous(T1, T2, Tc)
    m = discretise(T1, T2, Tc, Ts, mean_speed=True)
    x0 = np.array([0.3, 0.1, 0.4, 0.2])
    u = 1.7
    tau = (np.arange(2000) + 0.5) * Ts / 2000  # midpoint rule
    Acl = np.block([[A, B], [np.zeros((1, 5))]])
    w1 = [(expm(Acl * t) @ np.append(x0, u))[0] for t in tau]
    x1 = m.Ad @ x0 + m.Bd[:, 0] * u
    assert float((m.H @ x1)[0]) + m.D * u == pytest.approx(float(np.mean(w1)), abs=1e-9)
    assert m.observable()


def test_input_weights_give_the_mean_torque_of_a_first_order_loop() -> None:
    """a0 me(k) + a1 me(k-1) is the mean of the first-order response over the period."""
    assert input_weights(0.0, Ts) == (1.0, 0.0)
    Tm, me0, me_ref = 0.0005, 0.2, 1.0
    t = (np.arange(10000) + 0.5) * Ts / 10000
    me_t = me_ref + (me0 - me_ref) * np.exp(-t / Tm)
    me1 = me_ref + (me0 - me_ref) * math.exp(-Ts / Tm)
    a0, a1 = input_weights(Tm, Ts)
    assert a0 + a1 == pytest.approx(1.0)
    assert a0 * me1 + a1 * me0 == pytest.approx(float(me_t.mean()), abs=1e-8)


def test_bad_model_settings_are_config_errors() -> None:
    """An unknown discretisation or a non-positive time constant is one ConfigError."""
    with pytest.raises(ConfigError, match="discretisation"):
        discretise(T1, T2, Tc, Ts, method="tustin")
    with pytest.raises(ConfigError, match="Tc"):
        discretise(T1, T2, float("nan"), Ts)
