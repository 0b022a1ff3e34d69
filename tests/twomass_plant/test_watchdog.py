"""CommandWatchdog stepped period by period: hold, trip, ramp, resume, stale commands."""

from __future__ import annotations

import math

import pytest

from twomass_plant.watchdog import RAMP_SAMPLES, CommandWatchdog, WatchdogEvent

TS_NS = 1_000_000


class Rig:
    """The plant's side of the watchdog: publish sample k, then step with a command."""

    def __init__(self, timeout: int = 10) -> None:
        """A watchdog of ``timeout`` periods at sample 0, measurement 0 published."""
        self.wd = CommandWatchdog(timeout)
        self.k = 0
        self.wd.published(0)

    def period(self, me_ref: float | None, *, stamp: int | None = None,
               skipped: int = 0) -> WatchdogEvent | None:
        """One plant step; ``me_ref`` None: no command arrived (else stamped ``stamp``)."""
        cmd = None if me_ref is None else (self.k * TS_NS if stamp is None else stamp,
                                           me_ref)
        ev = self.wd.step(cmd, skipped)
        self.k += 1 + skipped
        self.wd.published(self.k * TS_NS)
        return ev


def test_fresh_commands_are_held_and_the_start_is_no_stall() -> None:
    """Before the first command nothing trips; a command is held until the next one."""
    rig = Rig(timeout=3)
    for _ in range(20):
        assert rig.period(None) is None
    assert not rig.wd.tripped and rig.wd.me_ref == 0.0
    rig.period(0.4)
    assert rig.wd.me_ref == 0.4
    rig.period(None)
    rig.period(None)
    assert rig.wd.me_ref == 0.4 and not rig.wd.tripped


def test_trip_after_timeout_periods_then_ramp_to_zero_and_stay() -> None:
    """``timeout`` periods without a fresh command: linear ramp over RAMP_SAMPLES, then 0."""
    rig = Rig(timeout=5)
    rig.period(0.5)
    for _ in range(4):
        assert rig.period(None) is None
        assert rig.wd.me_ref == 0.5
    ev = rig.period(None)
    assert ev == WatchdogEvent(True, 5, 1, "no fresh /twomass/command for 5 periods "
                               "(allowed 5): torque reference 0.5000 p.u. ramps to zero "
                               f"over {RAMP_SAMPLES} samples")
    assert rig.wd.tripped and rig.wd.trips == 1
    ramp = [rig.wd.me_ref]
    for _ in range(RAMP_SAMPLES + 5):
        assert rig.period(None) is None
        ramp.append(rig.wd.me_ref)
    expected = [0.5 * (1 - i / RAMP_SAMPLES) for i in range(1, RAMP_SAMPLES + 1)]
    assert ramp[:RAMP_SAMPLES] == pytest.approx(expected, abs=1e-15)
    assert ramp[RAMP_SAMPLES:] == [0.0] * 6


def test_missed_periods_advance_the_ramp() -> None:
    """A late step that covers 1 + skipped periods moves the ramp as far."""
    rig = Rig(timeout=1)
    rig.period(1.0)
    rig.period(None)  # trips: first ramp sample
    assert rig.wd.me_ref == pytest.approx(1 - 1 / RAMP_SAMPLES)
    rig.period(None, skipped=3)
    assert rig.wd.me_ref == pytest.approx(1 - 5 / RAMP_SAMPLES)
    rig.period(None, skipped=50)
    assert rig.wd.me_ref == 0.0


def test_the_first_fresh_command_resumes() -> None:
    """A fresh command ends the trip at once, with that command; the count stays."""
    rig = Rig(timeout=2)
    rig.period(0.3)
    rig.period(None)
    assert rig.period(None) is not None
    rig.period(None)
    ev = rig.period(-0.2)
    assert ev == WatchdogEvent(False, 3, 1, "fresh commands again after 3 periods without")
    assert not rig.wd.tripped and rig.wd.me_ref == -0.2
    for _ in range(2):
        rig.period(None)
    assert rig.wd.tripped and rig.wd.trips == 2


def test_stale_or_not_finite_commands_are_no_commands() -> None:
    """Stamped before the last ``timeout`` measurements, or NaN: counted as none."""
    rig = Rig(timeout=3)
    rig.period(0.3)
    for _ in range(5):
        rig.period(None)
    assert rig.wd.tripped
    ev = rig.period(0.9, stamp=0)  # a backlog from before the cut
    assert ev is None and rig.wd.tripped
    assert rig.period(math.nan) is None and rig.wd.tripped
    # A command on one of the last three measurements is fresh, though not the newest.
    assert rig.period(0.1, stamp=(rig.k - 2) * TS_NS) is not None
    assert rig.wd.me_ref == 0.1


def test_timeout_zero_never_trips() -> None:
    """command_timeout 0: off; commands are still held."""
    rig = Rig(timeout=0)
    rig.period(0.7)
    for _ in range(100):
        assert rig.period(None) is None
    assert rig.wd.me_ref == 0.7 and not rig.wd.tripped


def test_timeout_zero_takes_a_late_controller_s_commands() -> None:
    """Off, the watchdog judges no command stale: a controller a few periods behind
    (its commands answer older measurements) still moves the torque; NaN is no command."""
    rig = Rig(timeout=0)
    for k in range(1, 50):
        rig.period(0.01 * k, stamp=max(rig.k - 3, 0) * TS_NS)
        assert rig.wd.me_ref == pytest.approx(0.01 * k)
    rig.period(math.nan)
    assert rig.wd.me_ref == pytest.approx(0.49)


def test_a_new_timeout_applies_from_the_next_step() -> None:
    """``twomass param set /plant command_timeout N`` on a running plant: longer waits
    longer, 0 never trips, and a command stamped within the new window is fresh."""
    rig = Rig(timeout=2)
    rig.period(0.3)
    rig.wd.set_timeout(0)
    for _ in range(50):
        assert rig.period(None) is None
    assert not rig.wd.tripped and rig.wd.me_ref == 0.3
    rig.wd.set_timeout(20)
    for _ in range(16):
        assert rig.period(None) is None
    rig.period(0.2, stamp=(rig.k - 15) * TS_NS)  # 15 periods old: fresh for 20
    assert rig.wd.me_ref == 0.2 and not rig.wd.tripped
    for _ in range(19):
        assert rig.period(None) is None
    assert rig.period(None) is not None and rig.wd.tripped
