"""The closed-loop figures of merit on synthetic signals whose values are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twomass_sim.performance import (
    Step,
    itae,
    overshoot_percent,
    performance,
    settling_time_s,
    steps,
    torsion_rms,
)

TS = 0.001


def first_order(t: np.ndarray, t0: float, a: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """A reference step of height ``a`` at ``t0`` and the first-order response to it."""
    on = t >= t0 - 1e-12
    w_ref = np.where(on, a, 0.0)
    w2 = np.where(on, a * (1.0 - np.exp(-(t - t0) / tau)), 0.0)
    return w_ref, w2


def second_order(t: np.ndarray, t0: float, before: float, after: float, w0: float,
                 xi: float) -> tuple[np.ndarray, np.ndarray]:
    """A jump of w_ref from ``before`` to ``after`` at ``t0`` and an underdamped response."""
    on = t >= t0 - 1e-12
    tt = np.where(on, t - t0, 0.0)
    wd = w0 * math.sqrt(1 - xi * xi)
    unit = 1 - np.exp(-xi * w0 * tt) * (np.cos(wd * tt) + xi / math.sqrt(1 - xi * xi)
                                         * np.sin(wd * tt))
    return np.where(on, after, before), before + (after - before) * unit


def test_itae_of_a_first_order_step_is_a_tau_t0_plus_tau() -> None:
    """ITAE of a first-order response: integral of t a exp(-(t - t0)/tau) = a tau (t0 + tau)."""
    t = np.arange(4000) * TS
    w_ref, w2 = first_order(t, 0.1, 0.5, 0.05)
    assert itae(w_ref, w2, TS) == pytest.approx(0.5 * 0.05 * (0.1 + 0.05), rel=0.01)
    assert itae(w_ref, w_ref, TS) == 0.0


def test_first_order_step_has_no_overshoot_and_settles_in_tau_ln50() -> None:
    """A first-order response never passes its reference; it is within 2 % after tau ln 50."""
    t = np.arange(2000) * TS
    w_ref, w2 = first_order(t, 0.1, 0.5, 0.05)
    (st,) = steps(w_ref)
    assert (st.start, st.end, st.before, st.after) == (100, 2000, 0.0, 0.5)
    assert overshoot_percent(w_ref, w2, st) == 0.0
    assert settling_time_s(w_ref, w2, st, TS) == pytest.approx(0.05 * math.log(50), abs=2 * TS)


def test_underdamped_reversal_overshoot_is_relative_to_the_step() -> None:
    """A reversal +0.2 -> -0.2 with xi = 0.5 overshoots by exp(-pi xi / sqrt(1 - xi^2)) of
    the step size 0.4, below the new reference; settling within 2 % is about 4/(xi w0)."""
    t = np.arange(3000) * TS
    w0, xi = 40.0, 0.5
    w_ref, w2 = second_order(t, 0.5, 0.2, -0.2, w0, xi)
    (st,) = steps(w_ref)
    assert st.size == pytest.approx(-0.4)
    want = 100 * math.exp(-math.pi * xi / math.sqrt(1 - xi * xi))
    assert overshoot_percent(w_ref, w2, st) == pytest.approx(want, rel=1e-3)
    ts = settling_time_s(w_ref, w2, st, TS)
    assert 3.0 / (xi * w0) < ts < 4.5 / (xi * w0)
    # The reported figure is the worst over the steps: a second, calmer step changes nothing.
    w_ref2 = np.concatenate((w_ref, np.full(3000, 0.0)))
    calm = np.concatenate((w2, -0.2 + 0.2 * (1 - np.exp(-np.arange(3000) * TS / 0.02))))
    perf = performance(w_ref2, calm, np.zeros(6000), TS)
    assert perf["overshoot_percent"] == pytest.approx(want, rel=1e-3)
    assert perf["settling_time_s"] == ts


def test_ramps_count_as_one_step_and_disturbances_end_a_window() -> None:
    """A ramp is one step from its start; a load change at sample 1000 ends its window."""
    t = np.arange(3000) * TS
    w_ref = np.interp(t, [0.0, 0.1, 0.4, 2.0, 2.5, 3.0], [0.0, 0.0, 0.5, 0.5, -0.5, -0.5])
    got = steps(w_ref, np.array([1000, 2800]))
    assert [(s.start, s.end, s.before, s.after) for s in got] == [
        (101, 1000, 0.0, 0.5), (2001, 2800, 0.5, -0.5)]
    assert steps(np.full(100, 0.3)) == []


def test_not_settled_before_the_next_event_is_nan_and_never_left_is_zero() -> None:
    """w2 still outside the band at the window's end: NaN, and the run's figure is NaN too."""
    w_ref = np.concatenate((np.zeros(10), np.ones(90)))
    slow = np.concatenate((np.zeros(10), np.linspace(0.0, 0.9, 90)))
    st = Step(10, 100, 0.0, 1.0)
    assert math.isnan(settling_time_s(w_ref, slow, st, TS))
    assert math.isnan(performance(w_ref, slow, np.zeros(100), TS)["settling_time_s"])
    assert settling_time_s(w_ref, w_ref, st, TS) == 0.0


def test_torsion_rms_of_a_ring_on_a_slow_trend_is_its_amplitude_over_root_2() -> None:
    """ms = trend + A sin(2 pi 10 Hz t): the 0.2 s centred average takes the linear trend
    out exactly and the ring almost entirely, leaving RMS A / sqrt(2)."""
    t = np.arange(5000) * TS
    a = 0.05
    ms = 0.3 + 0.1 * t + a * np.sin(2 * math.pi * 10.0 * t)
    assert torsion_rms(ms, TS) == pytest.approx(a / math.sqrt(2), rel=0.01)
    assert torsion_rms(0.3 + 0.1 * t, TS) == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(torsion_rms(np.zeros(100), TS))
