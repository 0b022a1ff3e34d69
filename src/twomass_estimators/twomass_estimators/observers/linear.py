"""What the Kalman filter and the Luenberger observer share: model settings and input handling."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twomass_common.config import param, validate
from twomass_common.errors import ConfigError
from twomass_estimators.base import MAX_GAP, SETTLE
from twomass_estimators.observers.model import (
    DISCRETISATIONS,
    N_X,
    StateSpace,
    discretise,
    input_weights,
)

__all__ = ["LinearObserver", "ModelConfig", "model_defaults"]


@dataclass(frozen=True)
class ModelConfig:
    """What an observer believes about the plant; defaults are the ``rig`` preset's."""

    T1: float = param(0.203, "motor time constant of the model (eq. 1)", unit="s", lo=0.0,
                      lo_open=True)
    T2: float = param(0.203, "load time constant of the model (eq. 2)", unit="s", lo=0.0,
                      lo_open=True)
    Tc: float = param(0.0026, "shaft stiffness time constant of the model (eq. 3)",
                      unit="s", lo=0.0, lo_open=True)
    Ts: float = param(0.001, "sampling period", unit="s", lo=0.0, lo_open=True)
    Tm: float = param(0.0005, "torque-loop time constant assumed when averaging the "
                      "measured torque over a period (0: me(k) was held)", unit="s", lo=0.0)
    mean_speed: bool = param(True, "the measured w1 is the mean over the last period "
                             "(encoder count difference), not the value at t_k")
    mf1_c: float = param(0.02, "Coulomb friction torque of the motor, compensated in the "
                         "input (0 with mf1_v = 0: the purely linear model)", unit="p.u.",
                         lo=0.0)
    mf1_v: float = param(0.01, "viscous friction coefficient of the motor, compensated in "
                         "the input", unit="p.u.", lo=0.0)
    w_stick: float = param(0.002, "tanh width of the Coulomb friction", unit="p.u.", lo=0.0,
                           lo_open=True)
    discretisation: str = param("zoh", "sampling of the model: zoh (exact, matrix "
                                "exponential) or euler")

    def check(self, section: str) -> None:
        """Range-check every field; an unknown discretisation is a ConfigError."""
        validate(self, section)
        if self.discretisation not in DISCRETISATIONS:
            raise ConfigError(f"parameter '{section}.discretisation' = "
                              f"{self.discretisation!r}: expected one of "
                              f"{', '.join(DISCRETISATIONS)}")

    def state_space(self) -> StateSpace:
        """The sampled model these settings describe."""
        return discretise(self.T1, self.T2, self.Tc, self.Ts, method=self.discretisation,
                          mean_speed=self.mean_speed)


def model_defaults(preset: str) -> dict[str, Any]:
    """Model settings that match a plant preset (its constants and its sensors)."""
    from twomass_plant.params import preset as plant_preset

    p = plant_preset(preset)
    return {"T1": p.T1, "T2": p.T2, "Tc": p.Tc, "Ts": p.Ts, "Tm": p.Tm,
            "mean_speed": p.ppr > 0, "mf1_c": p.mf1_c, "mf1_v": p.mf1_v,
            "w_stick": p.w_stick}


class LinearObserver:
    """Predict with the measured torque, correct with the measured speed; NaN-safe.

    A sample whose me is not finite is predicted with the last finite me; a sample
    whose w1 is not finite is predicted only. Either is counted in ``rejected`` and
    never reaches the state.

    With ``start_from_first_sample`` the first sample after a reset sets the state, the
    drive taken to be in steady state there: w2 = w1, ms = mL = me less the motor
    friction at w1, the torque of the period before equal to me. At standstill that is
    the rest state; joined while the drive runs, it is the nearest state one sample can
    tell. ``set_state`` cancels it (a start chosen by the caller).

    Missed samples (``bridge``): up to ``max_gap`` periods are predicted through,
    without correction, once the sample after the gap is there. Their torque is what the
    torque loop (time constant Tm) makes of a command held over the gap, as a converter
    holds its last reference: from the torque before the gap towards the level that
    ends at the torque measured after it (past ``trust_gap`` periods the estimate is
    then not valid for ``settle`` samples);
    a longer gap re-initialises from the next sample (as ``start_from_first_sample``
    does, whatever that is set to), which is then not ``valid`` for
    ``settle`` samples.
    """

    name = "linear_observer"
    connections: int | None = None
    start_from_first_sample = False
    max_gap = 4 * MAX_GAP  # periods bridged at most: a model predicts further than a window
    trust_gap = 4 * MAX_GAP  # a longer bridged gap leaves the estimate not valid a while
    settle = SETTLE  # samples not valid after a re-initialisation

    def __init__(self, cfg: ModelConfig) -> None:
        """Sample the model of ``cfg``."""
        self.model = cfg.state_space()
        self.a0, self.a1 = input_weights(cfg.Tm, cfg.Ts)
        self.Ts, self.Tm = cfg.Ts, cfg.Tm
        self._gap = 0  # periods missed before the next sample, predicted through at it
        self.mf1_c, self.mf1_v, self.w_stick = cfg.mf1_c, cfg.mf1_v, cfg.w_stick
        self.rejected = 0
        self._me_prev = 0.0  # p.u., last finite measured torque
        self._first = False  # the next sample sets the state (start_from_first_sample)
        self._unsettled = 0  # samples still to go before the estimate is valid again

    def reset(self) -> None:
        """Back to rest: zero state, zero torque history, no rejected samples."""
        self.rejected = 0
        self._me_prev = 0.0  # p.u., last finite measured torque
        self.set_state(np.zeros(N_X))
        self._first = self.start_from_first_sample
        self._unsettled = 0
        self._gap = 0

    @property
    def valid(self) -> bool:
        """Whether the newest estimate may be fed back (settled since a re-initialisation)."""
        return self._unsettled == 0

    def bridge(self, n: int) -> bool:
        """n periods were missed before the next sample: predicted through at that sample.

        A gap longer than ``trust_gap`` leaves the estimate not valid for ``settle``
        samples; one longer than ``max_gap`` re-initialises instead (False): the next
        sample starts the filter again, not valid for ``settle`` samples either.
        """
        if n <= 0:
            return True
        if n > self.max_gap:
            self.reset()
            # From the next sample, as a start from the first sample does: the drive
            # runs, and a zero state would be far off.
            self._first = True
            self._unsettled = self.settle
            return False
        self._gap = n
        if n > self.trust_gap:
            self._unsettled = self.settle  # until the corrections have pulled it back in
        return True

    def _predict_gap(self, n: int, me: float) -> None:
        """Predict through n missed periods, ``me`` the torque measured after them.

        The command held over the gap, me_ref, is the level a first-order torque loop
        reaches from me(before) in n + 1 periods to end at me(after):
        me(after) = me_ref + (me(before) - me_ref) a^(n+1), a = exp(-Ts / Tm).
        """
        me0 = self._me_prev
        a = math.exp(-self.Ts / self.Tm) if self.Tm > 0.0 else 0.0
        an = a ** (n + 1)
        me_ref = (me - an * me0) / (1.0 - an)
        prev = me0
        for i in range(1, n + 1):
            me_i = me_ref + (me0 - me_ref) * a ** i
            u = self.a0 * me_i + self.a1 * prev  # mean torque over the period, as in step
            prev = me_i
            if self.mf1_c or self.mf1_v:
                u -= self.friction(float(self.x[0]))
            self._predict(u)
        self._me_prev = prev

    def friction(self, w1: float) -> float:
        """Motor friction torque at speed w1 [p.u.] as the input compensates it."""
        return self.mf1_c * math.tanh(w1 / self.w_stick) + self.mf1_v * w1

    @property
    def x(self) -> np.ndarray:
        """The current estimate [w1, w2, ms, mL] [p.u.]."""
        raise NotImplementedError

    def set_state(self, x: np.ndarray) -> None:
        """Set the estimate [w1, w2, ms, mL] (e.g. a deliberately wrong start)."""
        raise NotImplementedError

    def _start(self, x: np.ndarray) -> None:
        """Set the state from the first sample (``start_from_first_sample``)."""
        self.set_state(x)

    def _predict(self, u: float) -> None:
        raise NotImplementedError

    def _correct(self, z: float) -> None:
        raise NotImplementedError

    def _estimate(self) -> tuple[float, float]:
        raise NotImplementedError

    def step(self, w1: float, me: float) -> tuple[float, float]:
        """Return (w2_hat, ms_hat) [p.u.] after the measurements of sample k."""
        bad = False
        if self._unsettled:
            self._unsettled -= 1
        if not math.isfinite(me):
            me, bad = self._me_prev, True
        if self._gap:
            self._predict_gap(self._gap, me)  # a torque not measured: the held one
            self._gap = 0
        if self._first and math.isfinite(w1):
            self._first = False
            ms0 = me - self.friction(w1)
            self._start(np.array([w1, w1, ms0, ms0]))
            self._me_prev = me
        u = self.a0 * me + self.a1 * self._me_prev  # mean torque over the period
        self._me_prev = me
        if self.mf1_c or self.mf1_v:
            # Motor friction at the last estimated w1: the linear model would see it as
            # shaft torque, since w1 alone cannot tell the two apart.
            u -= self.friction(float(self.x[0]))
        self._predict(u)
        if math.isfinite(w1):
            self._correct(w1 - self.model.D * u)
        else:
            bad = True
        if bad:
            self.rejected += 1
        return self._estimate()
