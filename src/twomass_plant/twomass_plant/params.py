"""Plant parameters and the three presets ``rig``, ``clean`` and ``ideal``."""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass

from twomass_common.config import param, validate
from twomass_common.errors import ConfigError

__all__ = ["MAX_SAMPLES", "PRESETS", "PlantParams", "check", "check_run", "preset"]

RPM = 2.0 * math.pi / 60.0
SECTION = "plant"
# Fields that may be +inf: the torque limit (inf: no limit). Every other float is finite.
INF_ALLOWED = frozenset({"me_max"})
# Longest run the offline simulator accepts: 2e6 samples (33 min at Ts = 1 ms), the
# same bound as the scenarios' own; a longer experiment is several runs.
MAX_SAMPLES = 2_000_000
# float64 values the loop keeps per sample: reference, two load torques, time, noise,
# 3 measured, 6 true, 3 command columns (before any estimator and the bag's messages).
# Most standard deviation of the torque noise [p.u.]: a thousand times the nominal torque
# is a measurement of noise only, and far from where any product of it overflows.
ME_NOISE_MAX = 1e3
BYTES_PER_SAMPLE = 8 * (3 + 1 + 1 + 3 + 6 + 3)
# The kernel computes with ppr as a double: larger counts would lose integers.
_INT_MAX = 2**53


@dataclass(frozen=True)
class PlantParams:
    """Every constant of the plant, per unit unless a unit is given."""

    T1: float = param(0.203, "mechanical time constant of the motor (eq. 1)", unit="s",
                      lo=0.0, lo_open=True)
    T2: float = param(0.203, "mechanical time constant of the load machine (eq. 2)",
                      unit="s", lo=0.0, lo_open=True)
    Tc: float = param(0.0026, "stiffness time constant of the shaft (eq. 3)", unit="s",
                      lo=0.0, lo_open=True)
    eps: float = param(0.02, "backlash width of the dead zone (eq. 4)", unit="p.u.", lo=0.0)
    mf1_c: float = param(0.02, "Coulomb friction torque of the motor", unit="p.u.", lo=0.0)
    mf1_v: float = param(0.01, "viscous friction coefficient of the motor", unit="p.u.",
                         lo=0.0)
    mf2_c: float = param(0.02, "Coulomb friction torque of the load machine", unit="p.u.",
                         lo=0.0)
    mf2_v: float = param(0.01, "viscous friction coefficient of the load machine",
                         unit="p.u.", lo=0.0)
    w_stick: float = param(0.002, "speed below which friction and passive load fade "
                           "out smoothly (tanh width)", unit="p.u.", lo=0.0, lo_open=True)
    Tm: float = param(0.0005, "time constant of the first-order torque loop (0: ideal)",
                      unit="s", lo=0.0)
    me_max: float = param(3.0, "converter torque limit (inf: none)", unit="p.u.", lo=0.0,
                          lo_open=True)
    Ts: float = param(0.001, "sampling period of the speed loop and the encoders",
                      unit="s", lo=0.0, lo_open=True)
    substeps: int = param(10, "RK4 integration substeps per sampling period", lo=1,
                          hi=10000)
    ppr: int = param(36000, "encoder pulses per revolution on both shafts (0: ideal "
                     "speed sensor)", lo=0)
    w_N: float = param(1450.0 * RPM, "nominal speed used for the per-unit conversion "
                       "(1450 rpm)", unit="rad/s", lo=0.0, lo_open=True)
    me_noise: float = param(0.002, "standard deviation of the noise on the measured "
                            "motor torque", unit="p.u.", lo=0.0)
    seed: int = param(0, "seed of the measurement noise", lo=0)

    def __post_init__(self) -> None:
        """Refuse a bad value however the parameters are built (override, replace, preset)."""
        check(self)

    @property
    def resonance(self) -> float:
        """Resonance angular frequency sqrt((T1+T2)/(T1 T2 Tc)) of the linear plant [1/s]."""
        return math.sqrt((self.T1 + self.T2) / (self.T1 * self.T2 * self.Tc))

    @property
    def antiresonance(self) -> float:
        """Anti-resonance angular frequency 1/sqrt(T2 Tc) [1/s]."""
        return 1.0 / math.sqrt(self.T2 * self.Tc)


def _unit(cfg: object, name: str) -> str:
    unit = next(f.metadata.get("unit", "") for f in dataclasses.fields(cfg)  # type: ignore[arg-type]
                if f.name == name)
    return f" {unit}" if unit else ""


def check(p: PlantParams, section: str = SECTION) -> None:
    """Refuse what single ranges miss: inf, a non-integer count, what the kernel divides by.

    The declared ranges and NaN come first (``validate``); each problem is one
    ConfigError line naming the parameter and what is expected.
    """
    validate(p, section)
    for f in dataclasses.fields(p):
        v = getattr(p, f.name)
        if isinstance(f.default, float) and not math.isfinite(v) and f.name not in INF_ALLOWED:
            raise ConfigError(f"parameter '{section}.{f.name}' = {v}{_unit(p, f.name)}: "
                              "expected a finite number")
        if isinstance(f.default, int) and (isinstance(v, bool) or not isinstance(v, int)):
            raise ConfigError(f"parameter '{section}.{f.name}' = {v!r}: expected an integer")
    if p.ppr > _INT_MAX:
        raise ConfigError(f"parameter '{section}.ppr' = {p.ppr}: expected <= 2**53")
    if p.me_noise > ME_NOISE_MAX:
        # A run draws Gaussian values of several sigma, and the estimators square and sum
        # the measured torque: bounded here, every signal of the run stays finite.
        raise ConfigError(f"parameter '{section}.me_noise' = {p.me_noise:g} p.u.: expected "
                          f"<= {ME_NOISE_MAX:g} p.u. (its few-sigma values must stay finite "
                          "in every signal)")
    # The kernel divides by these (eqs. 1-3, torque loop, tanh width, encoder speed): a
    # subnormal value passes "> 0" but its reciprocal is inf, and so would be dx/dt.
    divisors = ["T1", "T2", "Tc", "w_stick", "Ts", "w_N"] + (["Tm"] if p.Tm > 0.0 else [])
    for name in divisors:
        v = getattr(p, name)
        if not math.isfinite(1.0 / v):
            raise ConfigError(f"parameter '{section}.{name}' = {v}{_unit(p, name)}: expected "
                              f">= {sys.float_info.min}{_unit(p, name)} (its reciprocal "
                              "overflows)")
    if not p.Ts / p.substeps > 0.0:
        raise ConfigError(f"parameters '{section}.Ts' = {p.Ts} s, '{section}.substeps' = "
                          f"{p.substeps}: expected an RK4 step Ts/substeps > 0 s")
    # Speed quantum of the encoders, computed as tm_outputs does.
    if p.ppr > 0 and not math.isfinite(2.0 * math.pi / p.ppr / p.Ts / p.w_N):
        raise ConfigError(f"parameters '{section}.Ts' = {p.Ts} s, '{section}.w_N' = "
                          f"{p.w_N} rad/s: expected an encoder speed quantum "
                          "2 pi/(ppr Ts w_N) that is finite")


def check_run(p: PlantParams, duration: float, section: str = SECTION) -> int:
    """Return the sample count of a run of ``duration`` s; refuse 0 or more than MAX_SAMPLES.

    Called before any per-sample array is allocated, so that ``plant.Ts = 1e-9`` is one
    line instead of an out-of-memory crash.
    """
    ratio = duration / p.Ts
    if not ratio <= MAX_SAMPLES:  # also catches an infinite ratio
        n = f"{ratio:.3g}" if not math.isfinite(ratio) or ratio > 1e15 else f"{round(ratio)}"
        gib = ratio * BYTES_PER_SAMPLE / 2**30
        raise ConfigError(f"parameter '{section}.Ts' = {p.Ts} s: a {duration:g} s run would "
                          f"be {n} samples (at least {gib:.3g} GiB of memory); expected at "
                          f"most {MAX_SAMPLES} samples (Ts >= {duration / MAX_SAMPLES:.3g} s)")
    n_samples = int(round(ratio))
    if n_samples < 1:
        raise ConfigError(f"parameter '{section}.Ts' = {p.Ts} s: a {duration:g} s run would "
                          f"be 0 samples; expected at least 1 (Ts < {2 * duration:g} s)")
    return n_samples


_IDEAL_SENSORS = {"ppr": 0, "me_noise": 0.0}
PRESETS: dict[str, dict[str, float | int]] = {
    # Everything on: the laboratory rig.
    "rig": {},
    # The same nonlinear plant, ideal sensors: the paper's simulation conditions.
    "clean": dict(_IDEAL_SENSORS),
    # Linear two-mass system: what eqs. 5-8 were derived for.
    "ideal": {**_IDEAL_SENSORS, "eps": 0.0, "mf1_c": 0.0, "mf1_v": 0.0, "mf2_c": 0.0,
              "mf2_v": 0.0, "Tm": 0.0, "me_max": math.inf},
}


def preset(name: str) -> PlantParams:
    """Return the parameters of a named preset; an unknown name is a ConfigError."""
    if name not in PRESETS:
        raise ConfigError(
            f"unknown plant preset {name!r} (expected one of: {', '.join(PRESETS)})"
        )
    out = dataclasses.replace(PlantParams(), **PRESETS[name])  # type: ignore[arg-type]
    validate(out, "plant")
    return out
