"""Plant parameters and the three presets ``rig``, ``clean`` and ``ideal``."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from twomass_common.config import param, validate
from twomass_common.errors import ConfigError

__all__ = ["PRESETS", "PlantParams", "preset"]

RPM = 2.0 * math.pi / 60.0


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

    def packed(self) -> np.ndarray:
        """Return the float vector the JIT kernels read (layout: ``dynamics.P_*``)."""
        return np.array(
            [self.T1, self.T2, self.Tc, self.eps, self.mf1_c, self.mf1_v, self.mf2_c,
             self.mf2_v, self.w_stick, self.Tm, self.me_max, self.Ts, float(self.substeps),
             float(self.ppr), self.w_N],
            dtype=np.float64,
        )

    @property
    def resonance(self) -> float:
        """Resonance angular frequency sqrt((T1+T2)/(T1 T2 Tc)) of the linear plant [1/s]."""
        return math.sqrt((self.T1 + self.T2) / (self.T1 * self.T2 * self.Tc))

    @property
    def antiresonance(self) -> float:
        """Anti-resonance angular frequency 1/sqrt(T2 Tc) [1/s]."""
        return 1.0 / math.sqrt(self.T2 * self.Tc)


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
