"""Bumpless transfer: a change of feedback source or gains leaves me_ref continuous."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twomass_control.controller import ControllerParams, SpeedController, gains
from twomass_control.transfer import bumpless_integrator, unlimited_output

P = ControllerParams()
W_REF, W1 = 0.5, 0.45
OLD_FB = (0.44, 0.30)  # (w2, ms) of the source in use at the switch sample
NEW_FB = (0.40, 0.55)  # of the source switched to: another estimate of the same sample


def test_unlimited_output_is_eq_9_with_both_feedbacks() -> None:
    """u = KP e + x_I - k1 ms, e = w_ref - w1 - k2 (w1 - w2)."""
    g = gains(P)
    x_I, w2, ms = 0.2, 0.43, 0.1
    e = W_REF - W1 - g.k2 * (W1 - w2)
    assert unlimited_output(g, x_I, W_REF, W1, w2, ms) == pytest.approx(
        g.KP * e + x_I - g.k1 * ms, rel=1e-15)


def test_without_the_transfer_u_would_jump() -> None:
    """The step a new source makes in u: KP k2 (w2_new - w2_old) - k1 (ms_new - ms_old)."""
    g = gains(P)
    jump = (unlimited_output(g, 0.2, W_REF, W1, *NEW_FB)
            - unlimited_output(g, 0.2, W_REF, W1, *OLD_FB))
    expect = g.KP * g.k2 * (NEW_FB[0] - OLD_FB[0]) - g.k1 * (NEW_FB[1] - OLD_FB[1])
    assert jump == pytest.approx(expect, rel=1e-12) and abs(jump) > 0.01


@pytest.mark.parametrize(("old_fb", "new_fb", "new_params", "to_none"), [
    (True, True, P, False),  # estimator to estimator
    (True, False, P, True),  # to none: the classical PI, k1 = k2 = 0
    (False, True, P, False),  # from none back to a source
    (True, True, dataclasses.replace(P, w0=30.0), False),  # new gains, same source
], ids=["source", "to-none", "from-none", "gains"])
def test_the_switch_sample_gives_the_old_me_ref(old_fb: bool, new_fb: bool,
                                                new_params: ControllerParams,
                                                to_none: bool) -> None:
    """At the switch sample the new controller, with the moved integrator, gives the very
    me_ref the old one would have (the C kernel's step, not the formula)."""
    old = SpeedController(P, feedbacks=old_fb)
    rng = np.random.default_rng(1)
    for _ in range(50):  # some history in the integrator
        old.step(W_REF, W1 + 0.01 * rng.normal(), OLD_FB[0], OLD_FB[1])
    x_I = float(old.integ[0])
    new = SpeedController(new_params, feedbacks=new_fb)
    new.integ[0] = bumpless_integrator(x_I, W_REF, W1, old=old.gains, old_fb=OLD_FB,
                                       new=new.gains, new_fb=NEW_FB)
    assert (new.gains.k1 == new.gains.k2 == 0.0) == to_none
    me_old = old.step(W_REF, W1, *OLD_FB)
    me_new = new.step(W_REF, W1, *NEW_FB)
    assert abs(me_old) < P.me_max  # not limited: the comparison is of u itself
    assert me_new == pytest.approx(me_old, abs=1e-12)


def test_equal_sources_and_gains_leave_the_integrator_alone() -> None:
    """Nothing changes: x_I stays exactly as it was."""
    g = gains(P)
    assert bumpless_integrator(0.25, W_REF, W1, old=g, old_fb=OLD_FB, new=g,
                               new_fb=OLD_FB) == 0.25
