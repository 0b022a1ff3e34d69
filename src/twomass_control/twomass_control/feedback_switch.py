"""Which source feeds w2 and ms back to the speed controller, and how it changes.

The speed controller (eqs. 5-9) with its feedback switch, as a state machine that
decides from the values and times it is handed and knows no ROS. Per source it is given
a sample (value, valid): a value that is not valid (an estimator that has not settled,
or lost its track) is never fed back.

- **Switch** (``request``): the new source is made pending while the old one stays in
  use (make before break); the switch happens at the first sample at which both have
  delivered, the new one a valid value (``none`` delivers at once). At that sample the
  integrator absorbs the step the new source makes (``twomass_control.transfer``), so
  me_ref does not jump.
- **Refused**: a pending source that delivers nothing within ``switch_wait`` =
  max(timeout, ``SWITCH_WAIT``) is given up.
- **Fallback**: when the source in use stays silent for ``timeout`` (the caller says
  how long it has been, in its own time: wall clock in lockstep, sample time in real
  time), or its values are not valid for ``timeout`` of sample time, the switch goes
  to the fallback (``none`` if the fallback does not publish or is the silent source)
  the same bumpless way.
- **Reload**: a new model of the source in use (another frame id) is absorbed by the
  integrator too.
- While the source in use delivers nothing (or nothing valid) its last valid value is
  fed back.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from twomass_common.sources import FEEDBACK_BUILTIN, NONE
from twomass_control.controller import ControllerParams, SpeedController
from twomass_control.transfer import bumpless_integrator

__all__ = ["ASKED", "LOCKSTEP_TIMEOUT", "NO_FEEDBACK", "REALTIME_TIMEOUT_SAMPLES",
           "SWITCH_WAIT", "FeedbackSwitch", "Sample", "StepResult", "SwitchEvent",
           "effective_timeout"]

Values = tuple[float, ...]
NO_FEEDBACK: Values = (0.0, 0.0)  # w2, ms passed on when nothing is fed back (k1 = k2 = 0)
# feedback_timeout 0 picks these: in lockstep a wall-clock wait long enough for a busy
# machine's hiccups, so a healthy run stays deterministic; in real time longer than the
# delivery lags seen between two topics of one sample on an overloaded 2-core machine
# (above 0.1 s at a load of 12), still short against the drive's T1 = 0.2 s.
LOCKSTEP_TIMEOUT = 2.0  # s of wall-clock time
REALTIME_TIMEOUT_SAMPLES = 250
# s of wall-clock time at least that a source being switched to has to deliver:
# subscribing takes a discovery round, which a loaded machine can stretch beyond a
# timeout that suits a source already flowing (2 s ran out behind a busy suite).
SWITCH_WAIT = 5.0
ASKED = "asked for"  # the reason of a switch somebody asked for


def effective_timeout(seconds: float, *, realtime: bool, Ts: float) -> float:
    """The feedback timeout [s] a ``feedback_timeout`` parameter means (0: the default)."""
    if seconds > 0:
        return seconds
    return REALTIME_TIMEOUT_SAMPLES * Ts if realtime else LOCKSTEP_TIMEOUT


class Sample(NamedTuple):
    """One source's (w2, ms) of a sample, and whether it may be fed back."""

    value: Values
    valid: bool = True


@dataclass(frozen=True)
class SwitchEvent:
    """A change of source: ``feedback_switch``, ``feedback_fallback`` or ``switch_refused``."""

    kind: str
    t_ns: int  # sample time
    old: str
    new: str
    reason: str


class StepResult(NamedTuple):
    """One sample's command and what was fed back for it."""

    me_ref: float
    w2: float
    ms: float
    event: SwitchEvent | None = None  # a switch completed at this sample


class FeedbackSwitch:
    """The speed controller and the source it is fed back from."""

    def __init__(self, cfg: ControllerParams, source: str, fallback: str = NONE,
                 timeout: float = LOCKSTEP_TIMEOUT) -> None:
        """Feed ``source`` back from the first sample on."""
        self.cfg = cfg
        self.source = source  # in use
        self.fallback = fallback
        self.timeout = timeout  # s
        self.ctrl = SpeedController(cfg, feedbacks=source != NONE)
        self.pending: str | None = None  # source being switched to
        self.reason = ""  # why the pending source was asked for
        self.since = 0.0  # caller's time [s] at which the switch was asked for
        self.last: Values = NO_FEEDBACK  # newest valid (w2, ms) used from the source in use
        self.last_t = 0  # stamp of the last command [ns]
        self._invalid_since: int | None = None  # stamp of the first of a not-valid stretch
        # Model of the source in use as last applied, and as last received: a change
        # marks a new model of the same source (a reload).
        self.frame = ""
        self.frame_now = ""

    @property
    def switch_wait(self) -> float:
        """How long a pending source may stay silent before it is given up [s]."""
        return max(self.timeout, SWITCH_WAIT)

    # -- what the caller is told or asks ------------------------------------------

    def received(self, frame: str) -> None:
        """The source in use delivered a sample made by model ``frame``."""
        self.frame_now = frame

    def set_params(self, cfg: ControllerParams) -> None:
        """New design parameters from the next sample on, keeping the integrator."""
        integ = float(self.ctrl.integ[0])
        self.cfg = cfg
        self.ctrl = SpeedController(cfg, feedbacks=self.source != NONE)
        self.ctrl.integ[0] = integ

    def cancel(self) -> bool:
        """Asked for the source in use again: drop a pending asked-for switch (True if so)."""
        if self.pending is not None and self.reason == ASKED:
            self.pending = None
            return True
        return False

    def request(self, source: str, reason: str, now: float) -> None:
        """Make ``source`` pending; it takes over at a sample both sources reached."""
        self.pending, self.reason, self.since = source, reason, now

    # -- one sample -----------------------------------------------------------------

    def step(self, t: int, w_ref: float, w1: float, fb: Sample | None,
             nxt: Sample | None = None, next_frame: str = "") -> StepResult:
        """Command of sample ``t`` [ns] from the sources' samples (None: not delivered).

        ``next_frame`` is the model of the pending source's newest sample.
        """
        if self.source == NONE:
            used = NO_FEEDBACK
        elif fb is not None and fb.valid:
            self._invalid_since = None
            used = fb.value
        else:
            if fb is not None and self._invalid_since is None:
                self._invalid_since = t
            used = self.last
        event = None
        if self.pending is not None and (self.pending == NONE or
                                         (nxt is not None and nxt.valid)):
            new_fb = nxt.value if nxt is not None else NO_FEEDBACK
            event = self._complete(t, w_ref, w1, used, new_fb, next_frame)
            used = new_fb
        elif self.frame_now != self.frame and self.source != NONE:
            # The same source with another model (a reload): absorb its step too.
            self.ctrl.integ[0] = bumpless_integrator(
                float(self.ctrl.integ[0]), w_ref, w1, old=self.ctrl.gains,
                old_fb=self.last, new=self.ctrl.gains, new_fb=used)
            self.frame = self.frame_now
        w2, ms = used
        me_ref = self.ctrl.step(w_ref, w1, w2, ms)
        if math.isfinite(me_ref):
            if self.source != NONE:
                self.last = used
            self.last_t = t
        return StepResult(me_ref, w2, ms, event)

    def _complete(self, t: int, w_ref: float, w1: float, old_fb: Sequence[float],
                  new_fb: Sequence[float], next_frame: str) -> SwitchEvent:
        """Make the pending source the one in use at sample ``t``, without a bump."""
        assert self.pending is not None
        old, new = self.source, self.pending
        ctrl = SpeedController(self.cfg, feedbacks=new != NONE)
        ctrl.integ[0] = bumpless_integrator(float(self.ctrl.integ[0]), w_ref, w1,
                                            old=self.ctrl.gains, old_fb=old_fb,
                                            new=ctrl.gains, new_fb=new_fb)
        self.ctrl = ctrl
        self.source = new
        if new != NONE:
            self.frame = self.frame_now = next_frame
        self.pending = None
        self._invalid_since = None
        return SwitchEvent("feedback_switch" if self.reason == ASKED else "feedback_fallback",
                           t, old, new, self.reason)

    # -- between samples ------------------------------------------------------------

    def watch(self, now: float, *, next_missing: bool, silent_for: float | None,
              publishes: Callable[[str], bool]) -> SwitchEvent | str | None:
        """Give up a silent pending source, or fall back from a silent source in use.

        ``now``: the caller's time [s] (as given to ``request``); ``next_missing``:
        the pending source is what the sample waits for, the source in use is not;
        ``silent_for``: how long the source in use has delivered nothing [s] (None:
        not known); ``publishes``: whether an estimator's source has a publisher.
        Returns the refusal event, the fallback source now pending (to subscribe), or
        None.
        """
        if self.pending is not None and self.pending != NONE \
                and now - self.since > self.switch_wait and next_missing:
            name, self.pending = self.pending, None
            return SwitchEvent("switch_refused", self.last_t, self.source, name,
                               f"{name} delivered nothing within {self.switch_wait:g} s")
        if self.source == NONE or (self.pending is not None and self.reason != ASKED):
            return None
        if silent_for is not None and silent_for > self.timeout:
            what = "delivered nothing"
        elif self._invalid_since is not None and \
                self.last_t - self._invalid_since > self.timeout * 1e9:
            what = "delivered no valid value"
        else:
            return None
        target = self.fallback
        if target not in FEEDBACK_BUILTIN and not publishes(target):
            target = NONE
        if target == self.source:
            target = NONE
        self.request(target, f"{self.source} {what} for {self.timeout:g} s; fallback {target}",
                     now)
        return target
