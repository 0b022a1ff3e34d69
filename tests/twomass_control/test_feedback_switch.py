"""FeedbackSwitch stepped sample by sample: switch, bumpless transfer, timeout, fallback, reload."""

from __future__ import annotations

import pytest

from twomass_control.controller import ControllerParams, SpeedController
from twomass_control.feedback_switch import (
    ASKED,
    LOCKSTEP_TIMEOUT,
    NO_FEEDBACK,
    SWITCH_WAIT,
    FeedbackSwitch,
    Sample,
    SwitchEvent,
    effective_timeout,
)

TS_NS = 1_000_000
W_REF, W1 = 0.3, 0.25
TRUE_FB = (0.24, 0.10)  # the plant's w2, ms at every sample of these tests
EST_FB = (0.28, 0.12)  # an estimator's, noticeably off: a switch without transfer jumps


def _switch(source: str = "true", fallback: str = "none",
            timeout: float = LOCKSTEP_TIMEOUT) -> FeedbackSwitch:
    return FeedbackSwitch(ControllerParams(), source, fallback, timeout)


def _settle(sw: FeedbackSwitch, fb: tuple[float, float] | None, n: int = 50,
            k0: int = 0) -> float:
    """Step ``n`` samples with the same inputs; returns the last me_ref."""
    me = 0.0
    for k in range(k0, k0 + n):
        me = sw.step(k * TS_NS, W_REF, W1, None if fb is None else Sample(fb)).me_ref
    return me


def _never(source: str) -> bool:
    return False


def test_fed_back_from_the_first_sample_as_a_bare_controller() -> None:
    """No switch asked for: the commands are the speed controller's to the bit."""
    sw = _switch("true")
    ref = SpeedController(ControllerParams(), feedbacks=True)
    for k in range(20):
        w1 = 0.01 * k
        res = sw.step(k * TS_NS, W_REF, w1, Sample(TRUE_FB))
        assert res.me_ref == ref.step(W_REF, w1, *TRUE_FB)
        assert (res.w2, res.ms, res.event) == (*TRUE_FB, None)
    none = _switch("none")
    pi = SpeedController(ControllerParams(), feedbacks=False)
    for k in range(5):
        res = none.step(k * TS_NS, W_REF, W1, None)
        assert res.me_ref == pi.step(W_REF, W1, 0.0, 0.0)
        assert (res.w2, res.ms) == NO_FEEDBACK


def test_switch_at_the_first_sample_both_sources_delivered_without_a_bump() -> None:
    """Pending until the new source delivers; at that sample me_ref is the old source's."""
    sw, twin = _switch("true"), _switch("true")  # twin: the same run without the switch
    _settle(sw, TRUE_FB)
    _settle(twin, TRUE_FB)
    sw.request("kalman", ASKED, now=0.0)
    assert sw.pending == "kalman" and sw.source == "true"
    # The new source has not delivered yet: the old one stays in use.
    res = sw.step(50 * TS_NS, W_REF, W1, Sample(TRUE_FB), None)
    assert res.event is None and sw.source == "true"
    assert res.me_ref == twin.step(50 * TS_NS, W_REF, W1, Sample(TRUE_FB)).me_ref
    x_I = float(sw.ctrl.integ[0])
    res = sw.step(51 * TS_NS, W_REF, W1, Sample(TRUE_FB), Sample(EST_FB), "kalman/1")
    assert res.event == SwitchEvent("feedback_switch", 51 * TS_NS, "true", "kalman", ASKED)
    assert sw.source == "kalman" and sw.pending is None and sw.frame == "kalman/1"
    assert (res.w2, res.ms) == EST_FB
    # Bumpless: the integrator took the step the new values make ...
    old = twin.step(51 * TS_NS, W_REF, W1, Sample(TRUE_FB)).me_ref
    assert res.me_ref == pytest.approx(old, abs=1e-12)
    # ... which, without the transfer, would have been a jump.
    bare = SpeedController(ControllerParams(), feedbacks=True)
    bare.integ[0] = x_I
    assert abs(bare.step(W_REF, W1, *EST_FB) - old) > 0.05


def test_switch_to_none_and_back_keeps_me_ref_and_the_gains() -> None:
    """To none: at the next sample, k1 = k2 = 0 from then on; back: bumpless too."""
    sw, twin = _switch("true"), _switch("true")
    _settle(sw, TRUE_FB)
    _settle(twin, TRUE_FB)
    old = SpeedController(ControllerParams(), feedbacks=True)
    old.integ[0] = sw.ctrl.integ[0]
    sw.request("none", ASKED, now=0.0)
    res = sw.step(50 * TS_NS, W_REF, W1, Sample(TRUE_FB))
    assert res.event is not None and res.event.new == "none"
    assert (res.w2, res.ms) == NO_FEEDBACK
    assert sw.ctrl.gains.k1 == sw.ctrl.gains.k2 == 0.0
    assert res.me_ref == pytest.approx(old.step(W_REF, W1, *TRUE_FB), abs=1e-12)
    # Back: the twin goes to none too and stays there.
    twin.request("none", ASKED, now=0.0)
    for k in (50, 51):
        twin.step(k * TS_NS, W_REF, W1, Sample(TRUE_FB))
    sw.step(51 * TS_NS, W_REF, W1, None)
    sw.request("true", ASKED, now=1.0)
    res = sw.step(52 * TS_NS, W_REF, W1, None, Sample(TRUE_FB), "")
    assert res.event is not None and res.event.new == "true"
    assert sw.ctrl.gains.k1 != 0.0
    assert res.me_ref == pytest.approx(twin.step(52 * TS_NS, W_REF, W1, None).me_ref,
                                       abs=1e-12)


def test_a_not_valid_value_is_never_fed_back() -> None:
    """Not valid: the last valid value is held; a pending source waits for a valid one."""
    sw = _switch("kalman")
    _settle(sw, EST_FB)
    res = sw.step(50 * TS_NS, W_REF, W1, Sample((9.0, 9.0), valid=False))
    assert (res.w2, res.ms) == EST_FB
    sw.request("nn_ff", ASKED, now=0.0)
    res = sw.step(51 * TS_NS, W_REF, W1, Sample(EST_FB), Sample((5.0, 5.0), valid=False))
    assert res.event is None and sw.pending == "nn_ff"
    res = sw.step(52 * TS_NS, W_REF, W1, Sample(EST_FB), Sample(TRUE_FB))
    assert res.event is not None and sw.source == "nn_ff"


def test_asking_for_the_source_in_use_cancels_a_pending_switch() -> None:
    """cancel(): an asked-for switch is dropped; a fallback under way is not."""
    sw = _switch("true")
    sw.request("kalman", ASKED, now=0.0)
    assert sw.cancel() and sw.pending is None
    assert not sw.cancel()
    sw.request("none", "true delivered nothing", now=0.0)
    assert not sw.cancel() and sw.pending == "none"


def test_a_pending_source_silent_beyond_the_switch_wait_is_refused() -> None:
    """switch_wait = max(timeout, SWITCH_WAIT); then switch_refused, the old source stays."""
    sw = _switch("true", timeout=0.25)
    assert sw.switch_wait == SWITCH_WAIT
    assert _switch(timeout=5.0).switch_wait == 5.0
    _settle(sw, TRUE_FB)
    sw.request("kalman", ASKED, now=10.0)
    assert sw.watch(10.0 + SWITCH_WAIT - 0.01, next_missing=True, silent_for=None,
                    publishes=_never) is None
    # Not refused while the source in use is what the sample waits for.
    assert sw.watch(10.0 + SWITCH_WAIT + 0.01, next_missing=False, silent_for=None,
                    publishes=_never) is None
    got = sw.watch(10.0 + SWITCH_WAIT + 0.01, next_missing=True, silent_for=None,
                   publishes=_never)
    assert got == SwitchEvent("switch_refused", 49 * TS_NS, "true", "kalman",
                              f"kalman delivered nothing within {SWITCH_WAIT:g} s")
    assert sw.pending is None and sw.source == "true"


@pytest.mark.parametrize(("fallback", "running", "target"), [
    ("none", False, "none"),
    ("luenberger", True, "luenberger"),
    ("luenberger", False, "none"),  # the fallback publishes nothing
    ("kalman", True, "none"),  # the fallback is the silent source itself
    ("true", False, "true"),
])
def test_timeout_falls_back(fallback: str, running: bool, target: str) -> None:
    """Silent beyond the timeout: the fallback becomes pending, then takes over bumplessly."""
    sw, twin = _switch("kalman", fallback, timeout=0.25), _switch("kalman")
    _settle(sw, EST_FB)
    _settle(twin, EST_FB)
    assert sw.watch(5.0, next_missing=False, silent_for=0.2,
                    publishes=lambda s: running) is None
    got = sw.watch(5.0, next_missing=False, silent_for=0.3, publishes=lambda s: running)
    assert got == target
    assert sw.pending == target
    assert sw.reason == f"kalman delivered nothing for 0.25 s; fallback {target}"
    # While a fallback is under way the silent source is not judged again.
    assert sw.watch(5.1, next_missing=False, silent_for=9.0, publishes=lambda s: running) \
        is None
    nxt = None if target == "none" else Sample(TRUE_FB)
    res = sw.step(50 * TS_NS, W_REF, W1, None, nxt)
    assert res.event is not None and res.event.kind == "feedback_fallback"
    assert (res.event.old, res.event.new) == ("kalman", target)
    # Bumpless against the silent source's last value, which is held meanwhile.
    assert res.me_ref == pytest.approx(twin.step(50 * TS_NS, W_REF, W1, None).me_ref,
                                       abs=1e-12)


def test_values_not_valid_for_the_timeout_fall_back() -> None:
    """Delivered but not valid for longer than the timeout of sample time: fallback."""
    sw = _switch("kalman", "true", timeout=0.01)
    _settle(sw, EST_FB)
    bad = Sample((0.0, 0.0), valid=False)
    for k in range(50, 60):
        sw.step(k * TS_NS, W_REF, W1, bad)
    assert sw.watch(1.0, next_missing=False, silent_for=0.0, publishes=_never) is None
    sw.step(61 * TS_NS, W_REF, W1, bad)
    assert sw.watch(1.0, next_missing=False, silent_for=0.0, publishes=_never) == "true"
    assert sw.reason == "kalman delivered no valid value for 0.01 s; fallback true"


def test_none_in_use_is_never_silent() -> None:
    """Nothing fed back: nothing to time out."""
    sw = _switch("none")
    assert sw.watch(100.0, next_missing=False, silent_for=99.0, publishes=_never) is None


def test_reload_of_the_source_in_use_is_bumpless() -> None:
    """Another frame id of the same source: the integrator absorbs the new model's step."""
    sw, twin = _switch("kalman"), _switch("kalman")
    for s in (sw, twin):
        s.received("kalman/1")
        _settle(s, EST_FB)
    sw.received("kalman/2")
    res = sw.step(60 * TS_NS, W_REF, W1, Sample(TRUE_FB))
    assert res.event is None and sw.frame == "kalman/2"
    old = twin.step(60 * TS_NS, W_REF, W1, Sample(EST_FB)).me_ref
    assert res.me_ref == pytest.approx(old, abs=1e-12)
    assert abs(res.me_ref - twin.step(61 * TS_NS, W_REF, W1, Sample(TRUE_FB)).me_ref) > 0.01


def test_new_design_parameters_keep_the_integrator() -> None:
    """set_params: new gains from the next sample, the integrator carried on."""
    sw = _switch("true")
    _settle(sw, TRUE_FB)
    integ = float(sw.ctrl.integ[0])
    sw.set_params(ControllerParams(w0=45.0, xi=1.0))
    assert float(sw.ctrl.integ[0]) == integ
    assert sw.ctrl.gains.KP == SpeedController(ControllerParams(w0=45.0, xi=1.0)).gains.KP


def test_effective_timeout() -> None:
    """0 means 2 s of wall-clock time in lockstep and 250 periods in real time."""
    assert effective_timeout(0.0, realtime=False, Ts=0.001) == LOCKSTEP_TIMEOUT
    assert effective_timeout(0.0, realtime=True, Ts=0.001) == pytest.approx(0.25)
    assert effective_timeout(0.7, realtime=True, Ts=0.001) == 0.7
