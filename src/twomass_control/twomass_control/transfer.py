"""Bumpless transfer: a change of feedback source (or of gains) leaves me_ref continuous.

The controller's output before the limit is (eq. 9 with the two feedbacks)::

    u = KP e + x_I - k1 ms,   e = w_ref - w1 - k2 (w1 - w2)

A new source brings other w2, ms (and ``none`` other gains: k1 = k2 = 0), so u would
jump by KP k2 (w2_new - w2_old) - k1 (ms_new - ms_old) at the switch. Moving the
integrator state x_I by the opposite amount at the same sample absorbs that step; from
then on the integrator works the difference off at the loop's own pace.
"""

from __future__ import annotations

from collections.abc import Sequence

from twomass_control.controller import Gains

__all__ = ["bumpless_integrator", "unlimited_output"]


def unlimited_output(g: Gains, x_I: float, w_ref: float, w1: float, w2: float,
                     ms: float) -> float:
    """u of eq. 9 with the k1, k2 feedbacks, before the torque limit [p.u.]."""
    e = w_ref - w1 - g.k2 * (w1 - w2)
    return g.KP * e + x_I - g.k1 * ms


def bumpless_integrator(x_I: float, w_ref: float, w1: float, *, old: Gains,
                        old_fb: Sequence[float], new: Gains, new_fb: Sequence[float]) -> float:
    """The integrator state that gives the new source and gains the old source's u.

    ``old_fb`` and ``new_fb`` are the (w2, ms) of the two sources at the switch sample.
    """
    u_old = unlimited_output(old, x_I, w_ref, w1, old_fb[0], old_fb[1])
    u_new = unlimited_output(new, x_I, w_ref, w1, new_fb[0], new_fb[1])
    return x_I + (u_old - u_new)
