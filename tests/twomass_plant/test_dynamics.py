"""The plant against the linear model, its resonance, the encoders and the presets."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import expm

from twomass_plant import Plant, PlantParams, preset
from twomass_plant import dynamics as d


def linear_matrices(p: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """A, B of eqs. 1-3 with eps = 0 and no friction; x = [w1, w2, ms], u = [me, mL]."""
    A = np.array([[0, 0, -1 / p.T1], [0, 0, 1 / p.T2], [1 / p.Tc, -1 / p.Tc, 0]])
    B = np.array([[1 / p.T1, 0], [0, -1 / p.T2], [0, 0]])
    return A, B


def test_no_backlash_no_friction_is_the_linear_plant() -> None:
    """eps = 0 and no friction give the linear plant: the exact ZOH solution to 1e-9."""
    p = preset("ideal")
    A, B = linear_matrices(p)
    n = 3
    M = expm(np.block([[A, B], [np.zeros((2, n + 2))]]) * p.Ts)
    Ad, Bd = M[:n, :n], M[:n, n:]
    rng = np.random.default_rng(3)
    plant = Plant(p)
    x = np.zeros(3)
    worst = 0.0
    for _ in range(2000):
        me, mL = rng.uniform(-1, 1), rng.uniform(-0.5, 0.5)
        plant.advance(me, mL, 0.0)
        x = Ad @ x + Bd @ np.array([me, mL])
        worst = max(worst, float(np.max(np.abs(plant.x[:3] - x))))
    assert worst < 1e-9


def test_open_loop_rings_at_the_resonance() -> None:
    """A twisted shaft let go rings at sqrt((T1+T2)/(T1 T2 Tc)) = 61.6 1/s (9.80 Hz)."""
    p = preset("ideal")
    plant = Plant(p, x0=np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0]))
    ms = []
    for _ in range(3000):
        plant.outputs()
        ms.append(plant.state[2])
        plant.advance(0.0)
    ms_a = np.array(ms)
    crossings = np.nonzero(np.diff(np.sign(ms_a)) != 0)[0]
    period = 2 * np.mean(np.diff(crossings)) * p.Ts
    assert 2 * math.pi / period == pytest.approx(p.resonance, rel=0.005)
    assert p.resonance == pytest.approx(61.6, abs=0.1)


def test_backlash_dead_zone() -> None:
    """Eq. 4: no shaft torque inside the gap, shifted by eps/2 outside it."""
    assert d.shaft_torque(0.009, 0.02) == 0.0
    assert d.shaft_torque(0.03, 0.02) == pytest.approx(0.02)
    assert d.shaft_torque(-0.03, 0.02) == pytest.approx(-0.02)
    assert d.shaft_torque(0.3, 0.0) == 0.3


def test_measured_speeds_lie_on_the_encoder_grid() -> None:
    """With 36000 ppr the measured speed is an integer number of counts per sample."""
    p = preset("rig")
    plant = Plant(p)
    quantum = 2 * math.pi / p.ppr / p.Ts / p.w_N
    assert quantum == pytest.approx(0.00115, abs=1e-5)
    w1 = []
    for k in range(3000):
        m = plant.outputs()
        w1.append((m.w1, m.w2))
        plant.advance(1.0 if k < 1500 else -1.0)
    counts = np.array(w1) / quantum
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    assert len(np.unique(np.round(counts[:, 0]))) > 20


def test_clean_and_ideal_sensors_are_exact() -> None:
    """Ideal sensors report the true speeds and torque."""
    for name in ("clean", "ideal"):
        plant = Plant(preset(name))
        for _ in range(100):
            m = plant.outputs()
            assert (m.w1, m.w2, m.me) == (plant.state[0], plant.state[1], plant.state[4])
            plant.advance(0.5)


def test_friction_is_smooth_through_zero_speed() -> None:
    """A slow reversal gives no chattering: w1 changes sign once."""
    p = dataclasses.replace(preset("clean"), mf1_c=0.05, mf2_c=0.05)
    plant = Plant(p)
    w1 = []
    for k in range(4000):
        plant.outputs()
        w1.append(plant.state[0])
        plant.advance(0.3 * math.sin(2 * math.pi * k / 4000.0 + 0.3))
    signs = np.sign(np.array(w1)[200:])
    signs = signs[signs != 0]
    assert np.count_nonzero(np.diff(signs)) <= 2


def test_torque_noise_is_seeded() -> None:
    """Measured torque noise repeats for a seed and differs between seeds."""
    def noise(seed: int) -> list[float]:
        plant = Plant(dataclasses.replace(preset("rig"), seed=seed))
        out = []
        for _ in range(1200):
            out.append(plant.outputs().me)
            plant.advance(0.0)
        return out
    assert noise(1) == noise(1)
    assert noise(1) != noise(2)
    assert np.std(noise(1)) == pytest.approx(preset("rig").me_noise, rel=0.1)


def test_torque_loop_is_first_order() -> None:
    """me follows a step of me_ref as 1 - exp(-t/Tm)."""
    p = preset("clean")
    plant = Plant(p)
    plant.advance(1.0)
    assert plant.x[d.X_ME] == pytest.approx(1 - math.exp(-p.Ts / p.Tm), rel=1e-4)  # RK4, h = Tm/5
