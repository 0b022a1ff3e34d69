"""The drive's command watchdog: no fresh torque command for too long ramps it to zero.

Like a converter's command timeout, in real time. Once a fresh command has arrived,
``timeout`` plant periods in a row without one trip the watchdog: the torque reference
ramps linearly from its held value to zero over ``ramp`` samples and stays there; the
first fresh command resumes normal operation. Fresh means finite and stamped with one of
the plant's last ``timeout`` published measurements (a command's stamp is the
measurement it used), counted in the plant's own steps, so a late plant step does not
make the controller look late and a backlog delivered after a cut link is no command
for now. The class decides from the stamps and values it is handed; it knows no clock.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from twomass_common import topics

__all__ = ["RAMP_SAMPLES", "CommandWatchdog", "WatchdogEvent"]

# Samples over which a tripped watchdog takes the torque reference to zero: a step to
# zero would excite the shaft's torsional mode as much as a step up.
RAMP_SAMPLES = 10


@dataclass(frozen=True)
class WatchdogEvent:
    """A trip (``tripped``) or a resume, as said on the events topic."""

    tripped: bool
    periods: int  # plant periods in a row without a fresh command
    trips: int  # trips so far, this one included
    reason: str


class CommandWatchdog:
    """Holds the newest fresh command (zero-order hold), trips, ramps and resumes."""

    def __init__(self, timeout: int, ramp: int = RAMP_SAMPLES) -> None:
        """``timeout`` plant periods without a fresh command trip it (0: never)."""
        self.timeout = timeout
        self.ramp = ramp
        self.me_ref = 0.0  # p.u., the torque reference to apply
        self.tripped = False
        self.trips = 0
        self._armed = False  # after the first fresh command: the start is no stall
        self._quiet = 0  # plant periods in a row without a fresh command
        # Stamps of the last measurements published: a command stamped older is stale.
        self._recent: deque[int] = deque(maxlen=max(timeout, 1))
        self._ramp_from = 0.0
        self._ramp_i = 0

    def set_timeout(self, timeout: int) -> None:
        """A new ``timeout`` [plant periods] from the next step on (0: never trip)."""
        self.timeout = timeout
        self._recent = deque(self._recent, maxlen=max(timeout, 1))

    def published(self, t_ns: int) -> None:
        """The plant published the measurement stamped ``t_ns``."""
        self._recent.append(t_ns)

    def fresh(self, t_ns: int, me_ref: float) -> bool:
        """Whether a command stamped ``t_ns`` is one for now: on one of the last
        ``timeout`` measurements; with the watchdog off (0), any finite one. (Off, the
        window of one measurement made every command of a controller one period late
        stale: the plant held its torque for up to seconds while the loop wound up.)"""
        if not math.isfinite(me_ref):
            return False
        return not self.timeout or (bool(self._recent) and t_ns >= self._recent[0])

    def step(self, command: tuple[int, float] | None,
             skipped: int = 0) -> WatchdogEvent | None:
        """One plant step over 1 + ``skipped`` periods; sets ``me_ref``, returns a change.

        ``command`` is the newest (stamp [ns], me_ref [p.u.]) that arrived since the
        last step, or None.
        """
        event = None
        if command is not None and self.fresh(*command):
            self.me_ref = command[1]  # held until a newer one arrives
            self._armed = True
            if self.tripped:
                self.tripped = False
                event = WatchdogEvent(False, self._quiet, self.trips,
                                      f"fresh commands again after {self._quiet} periods "
                                      "without")
            self._quiet = 0
        elif self._armed and self.timeout:
            self._quiet += 1
            if not self.tripped and self._quiet >= self.timeout:
                self._ramp_from, self._ramp_i = self.me_ref, 0
                self.tripped = True
                self.trips += 1
                event = WatchdogEvent(
                    True, self._quiet, self.trips,
                    f"no fresh {topics.COMMAND} for {self._quiet} periods (allowed "
                    f"{self.timeout}): torque reference {self._ramp_from:.4f} p.u. ramps to "
                    f"zero over {self.ramp} samples")
        if self.tripped:
            self._ramp_i = min(self._ramp_i + 1 + skipped, self.ramp)
            self.me_ref = self._ramp_from * (1.0 - self._ramp_i / self.ramp)
        return event
