"""Random excitation profiles: a seeded draw of reference segments, load pattern and tuning.

A profile is a ``Scenario`` (``scenarios.py``) built from one generator seeded ``seed``:
the speed reference is a sequence of segments, each of one kind of ``KINDS``; the load
torque is a sequence of steps and ramps, acting (``active``) or opposing the load speed
(``passive``, Fig. 10); the controller's design (w0, xi of eqs. 5-8) is one of
``TUNINGS``. Which kinds, loads and tunings may be drawn is a ``ProfileSpec``; the
networks of ``rig_plus`` are trained on profiles of a spec that leaves out every kind
the held-out suite (``heldout.py``) tests, so that its figures are on kinds never seen.

Reference segments (p.u.; a segment starts from wherever the last one ended):

- ``step``: a jump to a level of either sign, |w| in [step_min, w_max], then a hold;
- ``ramp``: a straight line to such a level over 0.1-0.8 s, then a hold;
- ``reversal``: a straight line through zero to a level of the other sign, over
  0.3-1.5 s, then a hold (slow crossings: friction and backlash at w = 0);
- ``triangle``: 1-3 periods of a triangle wave (amplitude 0.1-0.6, period 0.4-2 s);
- ``low_hold``: a short ramp to a low speed, |w| <= low_max (or standstill), held.

Pure: numpy's generator and arithmetic only, no file I/O (``twomass scenario random``
writes the YAML). The same seed and spec give the same profile on every machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twomass_common.errors import ConfigError
from twomass_common.scenarios import Scenario, Signal

__all__ = ["KINDS", "LOADS", "TUNINGS", "Profile", "ProfileSpec", "draw"]

KINDS = ("step", "ramp", "reversal", "triangle", "low_hold")
LOADS = ("active", "passive")
# Closed-loop designs (w0 [1/s], xi) a profile runs with; k2 >= 0 needs w0 <= 43.5 1/s
# on the rig (docs/control-design.md), 45 / 1 is the paper's rig setting.
TUNINGS: tuple[tuple[float, float], ...] = (
    (40.0, 0.7), (45.0, 1.0), (35.0, 0.8), (42.0, 0.9), (38.0, 0.6), (30.0, 0.5))
_ROUND_T = 3  # decimals of a breakpoint time [s]: whole milliseconds
_ROUND_V = 4  # decimals of a value [p.u.]


@dataclass(frozen=True)
class ProfileSpec:
    """What a random profile may contain, and its size."""

    kinds: tuple[str, ...] = KINDS
    loads: tuple[str, ...] = LOADS
    tunings: tuple[tuple[float, float], ...] = TUNINGS
    duration: float = 10.0  # s
    w_max: float = 0.9  # p.u., largest |w_ref|
    step_min: float = 0.1  # p.u., smallest |level| of a step, ramp or reversal
    low_max: float = 0.06  # p.u., largest |w| of a low-speed hold
    m_max: float = 0.8  # p.u., largest |mL|

    def check(self) -> None:
        """One ConfigError line for a spec no profile can be drawn from."""
        bad = [k for k in self.kinds if k not in KINDS]
        if not self.kinds or bad:
            raise ConfigError(f"profile kinds {','.join(bad) or '(none)'}: expected some "
                              f"of {', '.join(KINDS)}")
        bad = [x for x in self.loads if x not in LOADS]
        if not self.loads or bad:
            raise ConfigError(f"profile loads {','.join(bad) or '(none)'}: expected some "
                              f"of {', '.join(LOADS)}")
        if not self.tunings or any(not (w0 > 0 and xi > 0) for w0, xi in self.tunings):
            raise ConfigError("profile tunings: expected (w0 > 0, xi > 0) pairs")
        if not (1.0 <= self.duration <= 600.0):
            raise ConfigError(f"profile duration {self.duration:g} s: expected 1 to 600 s")
        if not (0.0 < self.low_max < self.step_min < self.w_max <= 1.0):
            raise ConfigError("profile speeds: expected 0 < low_max < step_min < w_max <= 1")
        if not (0.0 <= self.m_max <= 1.0):
            raise ConfigError(f"profile m_max {self.m_max:g}: expected 0 to 1 p.u.")


@dataclass(frozen=True)
class Profile:
    """A drawn profile: the scenario and what it was drawn as."""

    scenario: Scenario
    segments: tuple[str, ...]  # kind of every reference segment, in time order
    load: str  # active or passive
    tuning: tuple[float, float]  # (w0, xi)


class _Reference:
    """Breakpoints of the reference as segments append them."""

    def __init__(self) -> None:
        self.pts: list[tuple[float, float]] = [(0.0, 0.0)]
        self.t = 0.1  # s: every run starts at rest
        self.w = 0.0

    def to(self, dt: float, w: float) -> None:
        """A straight line from the present point to w after dt s (dt = 0: a jump)."""
        t1 = round(self.t + dt, _ROUND_T)
        w = round(float(w), _ROUND_V)
        self.pts += [(self.t, self.w), (t1, w)]
        self.t, self.w = t1, w

    def hold(self, dt: float) -> None:
        """Stay at the present value for dt s."""
        self.t = round(self.t + dt, _ROUND_T)


def _level(rng: np.random.Generator, spec: ProfileSpec, sign: float) -> float:
    return sign * float(rng.uniform(spec.step_min, spec.w_max))


def _sign(rng: np.random.Generator, w: float) -> float:
    """Mostly the other sign than w (reversals in both directions), sometimes the same."""
    away = -1.0 if w > 0 else 1.0
    return away if rng.random() < 0.7 else -away


def _segment(kind: str, ref: _Reference, rng: np.random.Generator,
             spec: ProfileSpec) -> None:
    if kind == "step":
        ref.to(0.0, _level(rng, spec, _sign(rng, ref.w)))
        ref.hold(rng.uniform(0.3, 1.2))
    elif kind == "ramp":
        ref.to(rng.uniform(0.1, 0.8), _level(rng, spec, _sign(rng, ref.w)))
        ref.hold(rng.uniform(0.2, 1.0))
    elif kind == "reversal":
        sign = -1.0 if ref.w > 0 else 1.0
        if abs(ref.w) < spec.step_min:  # get some speed first, so that zero is crossed
            ref.to(rng.uniform(0.1, 0.3), -sign * rng.uniform(spec.step_min, spec.w_max))
        ref.to(rng.uniform(0.3, 1.5), _level(rng, spec, sign))
        ref.hold(rng.uniform(0.2, 0.8))
    elif kind == "triangle":
        amp = float(rng.uniform(0.1, 0.6))
        room = max(0.0, spec.w_max - amp)
        mid = float(rng.uniform(-min(room, 0.3), min(room, 0.3)))
        period = float(rng.uniform(0.4, 2.0))
        ref.to(period / 4, mid + amp)
        for _ in range(int(rng.integers(1, 4))):
            ref.to(period / 2, mid - amp)
            ref.to(period / 2, mid + amp)
        ref.to(period / 4, mid)
    elif kind == "low_hold":
        w = 0.0 if rng.random() < 0.2 else float(rng.uniform(0.005, spec.low_max))
        ref.to(rng.uniform(0.05, 0.3), w * (1.0 if rng.random() < 0.5 else -1.0))
        ref.hold(rng.uniform(0.5, 1.5))
    else:  # pragma: no cover - ProfileSpec.check rejects it
        raise ConfigError(f"profile kind {kind!r}: expected one of {', '.join(KINDS)}")


def _load(load: str, rng: np.random.Generator, spec: ProfileSpec) -> Signal:
    """Steps and short ramps of mL; a passive load has a magnitude only (it opposes w2)."""
    pts: list[tuple[float, float]] = [(0.0, 0.0)]
    t, m = round(float(rng.uniform(0.2, 1.0)), _ROUND_T), 0.0
    while t < spec.duration:
        if rng.random() < 0.25:
            new = 0.0
        elif load == "passive":
            new = float(rng.uniform(0.1, spec.m_max))
        else:
            new = float(rng.uniform(-spec.m_max, spec.m_max))
        new = round(new, _ROUND_V)
        ramp = round(float(rng.uniform(0.02, 0.3)), _ROUND_T) if rng.random() < 0.3 else 0.0
        pts += [(t, m), (round(t + ramp, _ROUND_T), new)]
        t, m = round(t + ramp + float(rng.uniform(0.4, 1.6)), _ROUND_T), new
    return Signal(tuple(pts), "linear")


def draw(seed: int, spec: ProfileSpec | None = None) -> Profile:
    """The profile of ``seed`` under ``spec`` (default: every kind, load and tuning)."""
    spec = spec or ProfileSpec()
    spec.check()
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed {seed!r}: expected an integer >= 0")
    rng = np.random.default_rng(seed)
    load = str(spec.loads[int(rng.integers(len(spec.loads)))])
    w0, xi = spec.tunings[int(rng.integers(len(spec.tunings)))]
    ref = _Reference()
    kinds: list[str] = []
    while ref.t < spec.duration - 0.2:
        kind = str(spec.kinds[int(rng.integers(len(spec.kinds)))])
        _segment(kind, ref, rng, spec)
        kinds.append(kind)
    w_ref = Signal(tuple(ref.pts), "linear")
    scen = Scenario(f"random_{seed}", spec.duration, w_ref, _load(load, rng, spec), load,
                    seed, {"w0": float(w0), "xi": float(xi)})
    return Profile(scen, tuple(kinds), load, (float(w0), float(xi)))
