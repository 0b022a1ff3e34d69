"""The held-out suite: profiles of kinds the training of ``rig_plus`` never draws.

Written down before that set was trained, and never trained on. Each profile differs
from every training profile in one named way (``HELD_OUT[name].unseen``): the training
spec (``twomass_estimators.neural.shipped.PLUS_PROFILES``) draws steps, ramps and
reversals through zero with |w_ref| >= 0.1 p.u., load steps and ramps, and every tuning
of ``profiles.TUNINGS`` but (30, 0.5); a test checks that it draws none of these.

- ``triangle``: triangle waves of the reference, 0.5 p.u., periods 1-3 s, active load
  steps (unseen: triangle segments);
- ``low_speed``: holds at |w_ref| <= 0.06 p.u. and standstill, active load steps
  (unseen: low-speed holds);
- ``passive_w30``: steps and reversals, passive load, controller w0 = 30, xi = 0.5
  (unseen: that tuning);
- ``chirp``: a sine of the reference, 0.2 p.u., 0.3 to 3 Hz, constant active load
  (unseen: sine references);
- ``load_wave``: constant speeds with a sinusoidal active load, 0.5 p.u., 1 and 3 Hz
  (unseen: sinusoidal load torque).

``twomass evaluate --suite`` scores estimators on each of them and on ``testing``.
Pure: the profiles are built from arithmetic alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from twomass_common.scenarios import Scenario, Signal

__all__ = ["HELD_OUT", "HeldOut", "names"]


@dataclass(frozen=True)
class HeldOut:
    """A held-out profile: how to build it, and what about it training never saw."""

    build: Callable[[], Scenario]
    what: str
    unseen: str


def _lin(pts: list[tuple[float, float]]) -> Signal:
    return Signal(tuple((round(t, 4), round(v, 5)) for t, v in pts), "linear")


def _steps(pts: list[tuple[float, float]]) -> Signal:
    """Jumps at the given times: each value holds until the next point."""
    out: list[tuple[float, float]] = [(0.0, 0.0)]
    prev = 0.0
    for t, v in pts:
        out += [(t, prev), (t, v)]
        prev = v
    return _lin(out)


def _triangle() -> Scenario:
    pts = [(0.0, 0.0), (0.1, 0.0)]
    t = 0.1
    for period, cycles in ((2.0, 1), (1.0, 2), (3.0, 1)):
        for _ in range(cycles):
            for w, frac in ((0.5, 0.25), (-0.5, 0.5), (0.0, 0.25)):
                t += period * frac
                pts.append((t, w))
    load = _steps([(1.2, 0.3), (3.1, -0.4), (5.0, 0.0), (6.2, 0.5)])
    return Scenario("heldout_triangle", 8.0, _lin(pts), load, "active", 0)


def _low_speed() -> Scenario:
    levels = [(0.1, 0.03), (1.2, 0.06), (2.4, -0.02), (3.6, 0.0), (4.6, -0.06),
              (5.8, 0.01), (7.0, -0.04)]
    pts = [(0.0, 0.0)]
    w = 0.0
    for t, v in levels:
        pts += [(t, w), (t + 0.1, v)]  # 0.1 s ramps: no torque limit at these speeds
        w = v
    load = _steps([(0.7, 0.3), (1.8, -0.3), (3.0, 0.5), (4.1, 0.0), (5.3, -0.5),
                   (6.5, 0.2), (7.5, 0.0)])
    return Scenario("heldout_low_speed", 8.0, _lin(pts), load, "active", 0)


def _passive_w30() -> Scenario:
    ref = _steps([(0.1, 0.3), (1.5, 0.6), (3.0, -0.4), (4.5, 0.2), (6.0, -0.6)])
    load = _steps([(0.8, 0.5), (2.2, 0.2), (3.8, 0.7), (5.2, 0.0), (6.8, 0.4)])
    return Scenario("heldout_passive_w30", 8.0, ref, load, "passive", 0,
                    {"w0": 30.0, "xi": 0.5})


def _chirp() -> Scenario:
    # Instantaneous frequency from f0 to f1 over the run: phase 2 pi (f0 t + k t^2 / 2).
    f0, f1, dur, t0 = 0.3, 3.0, 8.0, 0.2
    k = (f1 - f0) / (dur - t0)
    pts = [(0.0, 0.0)]
    n = int((dur - t0) / 0.005)
    for i in range(n + 1):
        t = t0 + i * 0.005
        tau = t - t0
        pts.append((t, 0.2 * math.sin(2 * math.pi * (f0 * tau + 0.5 * k * tau * tau))))
    load = _steps([(0.1, 0.2)])
    return Scenario("heldout_chirp", dur, _lin(pts), load, "active", 0)


def _load_wave() -> Scenario:
    ref = _lin([(0.0, 0.0), (0.1, 0.0), (0.4, 0.4), (4.0, 0.4), (4.4, -0.3), (8.0, -0.3)])
    pts = [(0.0, 0.0)]
    for i in range(int(7.5 / 0.005) + 1):
        t = 0.5 + i * 0.005
        f = 1.0 if t < 4.2 else 3.0
        pts.append((t, 0.5 * math.sin(2 * math.pi * f * (t - 0.5))))
    return Scenario("heldout_load_wave", 8.0, ref, _lin(pts), "active", 0)


HELD_OUT: dict[str, HeldOut] = {
    "triangle": HeldOut(_triangle, "triangle waves of the reference, 0.5 p.u., periods "
                        "1-3 s, active load steps", "triangle segments"),
    "low_speed": HeldOut(_low_speed, "holds at |w_ref| <= 0.06 p.u. and standstill, "
                         "active load steps", "low-speed holds"),
    "passive_w30": HeldOut(_passive_w30, "steps and reversals, passive load, controller "
                           "w0 = 30, xi = 0.5", "the tuning w0 = 30, xi = 0.5"),
    "chirp": HeldOut(_chirp, "a sine of the reference, 0.2 p.u., 0.3 to 3 Hz, constant "
                     "active load", "sine references"),
    "load_wave": HeldOut(_load_wave, "constant speeds with a sinusoidal active load, "
                         "0.5 p.u., 1 and 3 Hz", "sinusoidal load torque"),
}


def names() -> list[str]:
    """The held-out profiles, in the order they are reported."""
    return list(HELD_OUT)
