"""PeriodMonitor: period jitter and missed deadlines of a loop stepping every Ts."""

from __future__ import annotations

import pytest

from twomass_nodes.timing import PeriodMonitor, PeriodSummary

TS = 0.001  # s


def _ticks(monitor: PeriodMonitor, periods: list[float], t0: float = 10.0) -> None:
    """Step at t0 and then after each of ``periods``."""
    t = t0
    monitor.tick(t)
    for p in periods:
        t += p
        monitor.tick(t)


def test_no_step_and_one_step_have_no_periods() -> None:
    """Before two steps there is no period: zero jitter and the nominal period."""
    m = PeriodMonitor(TS)
    assert m.summary() == PeriodSummary(0, 0, 0.0, 0.0, 0.0, TS)
    m.tick(5.0)
    assert m.summary() == PeriodSummary(1, 0, 0.0, 0.0, 0.0, TS)


def test_a_punctual_loop_has_no_jitter() -> None:
    """Every period exactly Ts: jitter 0, mean Ts, one tick per step."""
    m = PeriodMonitor(TS)
    _ticks(m, [TS] * 100, t0=0.0)
    s = m.summary()
    assert s.ticks == 101 and s.missed == 0 and s.missed_share == 0.0
    assert s.jitter_max == pytest.approx(0.0, abs=1e-12)
    assert s.period_mean == pytest.approx(TS)


def test_jitter_is_the_deviation_from_ts() -> None:
    """|period - Ts| per period: its median, 99th percentile and maximum."""
    m = PeriodMonitor(TS)
    periods = [TS] * 98 + [TS + 0.0004, TS - 0.0002]
    _ticks(m, periods)
    s = m.summary()
    assert s.ticks == 101
    assert s.jitter_p50 == pytest.approx(0.0, abs=1e-9)
    assert s.jitter_max == pytest.approx(0.0004, rel=1e-6)
    assert 0.0002 - 1e-9 <= s.jitter_p99 <= 0.0004 + 1e-9
    assert s.period_mean == pytest.approx(sum(periods) / len(periods))


def test_skipped_deadlines_count_as_missed() -> None:
    """A step that comes late by whole periods reports them missed; the share is of all due."""
    m = PeriodMonitor(TS)
    m.tick(0.0)
    m.tick(TS)
    m.tick(4 * TS, skipped=2)  # the deadlines at 2 Ts and 3 Ts passed without a step
    s = m.summary()
    assert s.ticks == 3 and s.missed == 2
    assert s.missed_share == pytest.approx(2 / 5)
    assert s.jitter_max == pytest.approx(2 * TS)


def test_the_ring_keeps_the_newest_periods() -> None:
    """Past ``capacity`` periods the oldest are overwritten; ticks still counts every step."""
    m = PeriodMonitor(TS, capacity=4)
    _ticks(m, [5 * TS] * 6 + [TS] * 4)  # the slow periods have all been overwritten
    s = m.summary()
    assert s.ticks == 11
    assert s.period_mean == pytest.approx(TS) and s.jitter_max == pytest.approx(0.0, abs=1e-9)
