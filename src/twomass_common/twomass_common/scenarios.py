"""Scenarios: the speed reference w_ref(t) and the load torque mL(t) of a run.

A scenario is built in (``BUILTIN``) or read from a YAML file of this shape
(``docs/scenarios.md``)::

    name: my_run
    duration: 3.0              # s
    load: active               # or passive: mL opposes the load speed (Fig. 10)
    w_ref:                     # p.u.
      interp: step             # step (hold) or linear; a repeated time is a jump
      points: [[0.0, 0.0], [0.1, 0.5]]
    mL:                        # p.u.
      interp: step
      points: [[0.0, 0.0], [1.0, 0.3]]
    controller: {w0: 40.0, xi: 0.7}   # optional: design defaults for this scenario

Random content (``training``, ``testing``) is generated from ``seed`` and is the same
on every machine for the same seed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twomass_common.config import load_yaml_mapping
from twomass_common.errors import ConfigError, ScenarioError
from twomass_common.loading import shorten

__all__ = ["BUILTIN", "MAX_POINTS", "MAX_SAMPLES", "Scenario", "Signal", "from_mapping",
           "ident_profile", "load"]

INTERPS = ("step", "linear")
LOADS = ("active", "passive")
# Most control samples one run may have: every run holds a few arrays of this length
# (reference, load, state, command, estimates), about 0.3 GB at this bound; a longer
# experiment is several runs, or a real-time graph with keep_running.
MAX_SAMPLES = 2_000_000
# Most breakpoints of one signal: a measured profile at 1 kHz for 10 s; more would make
# reading the file slower than the run.
MAX_POINTS = 10_000
MAX_NAME = 200  # characters of a scenario's name (it is in every bag and message)


@dataclass(frozen=True)
class Signal:
    """A piecewise signal given by breakpoints (t [s], value [p.u.])."""

    points: tuple[tuple[float, float], ...]
    interp: str = "step"

    def at(self, t: np.ndarray) -> np.ndarray:
        """Evaluate at the times ``t`` [s]; before the first point the first value holds."""
        ts = np.array([p[0] for p in self.points])
        vs = np.array([p[1] for p in self.points])
        # A tiny margin puts a breakpoint that falls on a sample instant at that sample.
        i = np.clip(np.searchsorted(ts, t + 1e-9, side="right") - 1, 0, len(ts) - 1)
        out = vs[i]
        if self.interp == "linear":
            j = np.minimum(i + 1, len(ts) - 1)
            dt = ts[j] - ts[i]
            ramp = (j > i) & (dt > 0) & (t >= ts[i])
            frac = np.where(ramp, (t - ts[i]) / np.where(dt > 0, dt, 1.0), 0.0)
            out = out + frac * (vs[j] - vs[i])
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain form for YAML and run records."""
        return {"interp": self.interp, "points": [list(p) for p in self.points]}


@dataclass(frozen=True)
class Scenario:
    """What a run plays: reference speed, load torque, and how the load acts."""

    name: str
    duration: float  # s
    w_ref: Signal
    mL: Signal
    load: str = "active"
    seed: int = 0
    controller: Mapping[str, float] = field(default_factory=dict)

    def n_samples(self, Ts: float) -> int:
        """Number of control samples of the run at sampling period ``Ts`` (bounded)."""
        n = int(round(self.duration / Ts))
        if n > MAX_SAMPLES:
            raise ScenarioError(
                f"scenario {shorten(self.name)}: duration {self.duration:g} s at Ts = {Ts:g} s is "
                f"{n} samples (expected at most {MAX_SAMPLES}, i.e. duration <= "
                f"{MAX_SAMPLES * Ts:g} s)")
        return n

    def samples(self, Ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return w_ref, mL_active, mL_passive at t_k = k Ts for every sample of the run."""
        t = np.arange(self.n_samples(Ts)) * Ts
        w_ref = self.w_ref.at(t)
        mL = self.mL.at(t)
        zero = np.zeros_like(mL)
        if self.load == "passive":
            return w_ref, zero, mL
        return w_ref, mL, zero

    def to_dict(self) -> dict[str, Any]:
        """Plain form: loading it back with ``from_mapping`` gives the same scenario."""
        return {"name": self.name, "duration": self.duration, "load": self.load,
                "seed": self.seed, "w_ref": self.w_ref.to_dict(), "mL": self.mL.to_dict(),
                "controller": dict(self.controller)}


def _steps(*pts: tuple[float, float]) -> Signal:
    return Signal(tuple((float(t), float(v)) for t, v in pts), "step")


def _random_profile(name: str, seed: int, duration: float, hold: tuple[float, float],
                    w_max: float, loads: tuple[float, ...]) -> Scenario:
    """Reversals over the whole speed range with steps and ramps, several load levels."""
    rng = np.random.default_rng(seed)
    w_pts: list[tuple[float, float]] = [(0.0, 0.0)]
    t, w = 0.1, 0.0
    while t < duration:
        # Alternate signs often so the data hold reversals in both directions.
        target = float(np.round(rng.uniform(0.05, w_max) * (-1 if w > 0 else 1)
                                * (1 if rng.random() < 0.8 else -1), 3))
        if rng.random() < 0.5:
            w_pts += [(t, w), (t, target)]  # a jump
        else:
            ramp = float(np.round(rng.uniform(0.1, 0.6), 3))
            w_pts += [(t, w), (t + ramp, target)]
            t += ramp
        w = target
        t = float(np.round(t + rng.uniform(*hold), 3))
    m_pts: list[tuple[float, float]] = [(0.0, 0.0)]
    t, m = float(np.round(rng.uniform(0.3, 1.0), 3)), 0.0
    while t < duration:
        new = float(rng.choice(loads))
        m_pts += [(t, m), (t, new)]
        m = new
        t = float(np.round(t + rng.uniform(0.4, 1.6), 3))
    return Scenario(name, duration, Signal(tuple(w_pts), "linear"),
                    Signal(tuple(m_pts), "linear"), "active", seed)


def _training() -> Scenario:
    return _random_profile("training", 11, 20.0, (0.5, 1.4), 0.95,
                           (0.0, 0.0, 0.2, -0.2, 0.4, -0.4, 0.6, -0.6, 0.8, -0.8))


def _testing() -> Scenario:
    return _random_profile("testing", 29, 10.0, (0.7, 1.8), 0.9,
                           (0.0, 0.3, -0.3, 0.5, -0.5, 0.7, -0.7))


def _rig(level: float) -> Callable[[], Scenario]:
    def build() -> Scenario:
        return Scenario(
            f"rig_0{int(round(level * 10))}", 4.0,
            _steps((0.0, 0.0), (0.1, level), (2.5, -level)),
            _steps((0.0, 0.0), (1.5, 0.8)),
            "passive", 0, {"w0": 45.0, "xi": 1.0},
        )
    return build


def ident_profile(seed: int = 5, duration: float = 10.0, bit: float = 0.004,
                  dither: float = 0.02) -> Scenario:
    """Identification run: speed steps and reversals with a PRBS on the reference.

    Levels over both directions, low speeds (friction) to 0.6 p.u., each held ~0.8 s;
    on top, a pseudo-random binary sequence of +-``dither`` p.u. switching every ``bit``
    s (seeded), which the controller's proportional part turns into a broadband torque
    dither that reaches past the resonance. The load machine is off (mL = 0).
    """
    rng = np.random.default_rng(seed)
    levels = (0.3, -0.3, 0.6, -0.6, 0.1, -0.1, 0.45, -0.45, 0.05, -0.2, 0.2, -0.05)
    hold = duration / len(levels)
    n_bits = int(round(duration / bit))
    bits = np.where(rng.random(n_bits) < 0.5, -dither, dither)
    pts: list[tuple[float, float]] = [(0.0, 0.0)]
    for i in range(n_bits):
        t = float(np.round(0.1 + i * bit, 6))
        if t >= duration:
            break
        level = levels[min(int(t // hold), len(levels) - 1)]
        pts.append((t, float(level + bits[i])))
    return Scenario("ident" if seed == 5 else f"ident_{seed}", duration,
                    Signal(tuple(pts), "step"), _steps((0.0, 0.0)), "active", seed,
                    {"w0": 30.0, "xi": 0.7})


BUILTIN: dict[str, Callable[[], Scenario]] = {
    "step": lambda: Scenario("step", 1.0, _steps((0.0, 0.0), (0.1, 0.1)),
                             _steps((0.0, 0.0))),
    "training": _training,
    "testing": _testing,
    # Fig. 8: ramped reversal (a drive's ramp generator keeps me_ref off its limit, where
    # no feedback could act) and load torque steps.
    "closed_loop": lambda: Scenario(
        "closed_loop", 4.0,
        Signal(((0.0, 0.0), (0.1, 0.0), (0.4, 0.5), (2.0, 0.5), (2.5, -0.5)), "linear"),
        _steps((0.0, 0.0), (1.0, 0.5), (3.0, 0.0)), "active", 0, {"w0": 40.0, "xi": 0.7}),
    "ident": ident_profile,
    "rig_02": _rig(0.2),
    "rig_04": _rig(0.4),
}


def _signal(data: Any, key: str, where: str) -> Signal:
    if not isinstance(data, Mapping) or "points" not in data:
        raise ScenarioError(f"{where}: '{key}' must be a mapping with 'points' "
                            "(and optional 'interp')")
    interp = data.get("interp", "step")
    if interp not in INTERPS:
        raise ScenarioError(f"{where}: {key}.interp = {shorten(interp)} (expected one of: "
                            f"{', '.join(INTERPS)})")
    pts = data["points"]
    if isinstance(pts, list) and len(pts) > MAX_POINTS:
        raise ScenarioError(f"{where}: {key}.points has {len(pts)} points (expected at most "
                            f"{MAX_POINTS})")
    try:
        if isinstance(pts, (str, Mapping)) or any(
                isinstance(p, (str, Mapping)) or len(p) != 2 for p in pts):
            raise ValueError(pts)
        if any(isinstance(v, (bool, str)) for p in pts for v in p):
            raise ValueError(pts)  # YAML true is 1 to float(); not a time or a value
        out = tuple((float(p[0]), float(p[1])) for p in pts)
        if not out:
            raise ValueError(pts)
    except (TypeError, ValueError, IndexError, KeyError, OverflowError):
        raise ScenarioError(f"{where}: {key}.points must be a non-empty list of "
                            "[t, value] pairs") from None
    if any(not (math.isfinite(t) and math.isfinite(v)) for t, v in out):
        raise ScenarioError(f"{where}: {key}.points must be finite numbers")
    if any(b[0] < a[0] for a, b in itertools.pairwise(out)):
        raise ScenarioError(f"{where}: {key}.points must be in non-decreasing time order")
    return Signal(out, interp)


def from_mapping(data: Mapping[str, Any], where: str) -> Scenario:
    """Build a scenario from its plain form; ``where`` names the source in errors."""
    known = {"name", "duration", "load", "seed", "w_ref", "mL", "controller"}
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{where}: expected a mapping with keys "
                            f"{', '.join(sorted(known))}")
    extra = set(data) - known
    if extra:
        raise ScenarioError(f"{where}: unknown key {shorten(sorted(map(str, extra))[0])} "
                            f"(expected: "
                            f"{', '.join(sorted(known))})")
    for key in ("duration", "w_ref"):
        if key not in data:
            raise ScenarioError(f"{where}: missing key {key!r}")
    raw = data["duration"]
    try:
        if isinstance(raw, bool):
            raise TypeError(raw)  # YAML true is 1 to float(); not a duration
        duration = float(raw)
    except (TypeError, ValueError, OverflowError):
        raise ScenarioError(f"{where}: duration = {shorten(raw)}: expected a number of "
                            "seconds") from None
    if not (math.isfinite(duration) and duration > 0):
        raise ScenarioError(f"{where}: duration = {shorten(data['duration'])}: expected > 0 s")
    load = data.get("load", "active")
    if load not in LOADS:
        raise ScenarioError(f"{where}: load = {shorten(load)} (expected one of: "
                            f"{', '.join(LOADS)})")
    ctrl = data.get("controller") or {}
    if not isinstance(ctrl, Mapping):
        raise ScenarioError(f"{where}: 'controller' must be a mapping such as {{w0: 45}}")
    seed = data.get("seed", 0)
    if isinstance(seed, float) and seed.is_integer():
        seed = int(seed)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{where}: seed = {shorten(seed)}: expected an integer >= 0")
    name = data.get("name", Path(where).stem)
    if not isinstance(name, (str, int, float)) or isinstance(name, bool):
        raise ScenarioError(f"{where}: name = {shorten(name)}: expected a text")
    if len(str(name)) > MAX_NAME:
        raise ScenarioError(f"{where}: name = {shorten(name)}: expected at most {MAX_NAME} "
                            "characters")
    mL = _signal(data["mL"], "mL", where) if "mL" in data else _steps((0.0, 0.0))
    return Scenario(str(name), duration, _signal(data["w_ref"], "w_ref", where), mL,
                    str(load), seed, dict(ctrl))


def load(name_or_path: str) -> Scenario:
    """Return a built-in scenario by name, or read one from a YAML file."""
    if name_or_path in BUILTIN:
        return BUILTIN[name_or_path]()
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        try:
            data = load_yaml_mapping(p, "scenario file")
        except ConfigError as exc:
            raise ScenarioError(str(exc)) from None
        return from_mapping(data, str(p))
    raise ScenarioError(f"unknown scenario {shorten(name_or_path)} (expected one of: "
                        f"{', '.join(BUILTIN)}, or a YAML file)")
