"""The shipped model sets: which network, input design and settings each name uses.

``twomass train-all`` follows this table for every measurement preset; the model files
record the same settings, so a shipped file says how it was made.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from twomass_common.profiles import TUNINGS, ProfileSpec
from twomass_estimators.neural.lm import LMConfig
from twomass_estimators.neural.register import PLUS, PLUS_NAMES, ROBUST, ROBUST_NAMES
from twomass_estimators.neural.train import TrainConfig

__all__ = ["CF", "PLUS", "PLUS_NAMES", "PLUS_PROFILES", "PLUS_RUNS", "PLUS_SEED", "PRESETS",
           "ROBUST", "ROBUST_DITHER_ME", "ROBUST_DITHER_W1", "ROBUST_NAMES", "ROBUST_RANGES",
           "ROBUST_RUNS", "ROBUST_SEED", "SHIPPED", "Recipe", "plus_plants", "plus_recipes",
           "recipes", "robust_plants", "robust_recipes"]

PRESETS = ("clean", "rig")
# ROBUST, ROBUST_NAMES: the model set trained over randomised plants (docs/robustness.md).


@dataclass(frozen=True)
class Recipe:
    """How to make one shipped estimator: train settings, and whether to prune it."""

    name: str
    cfg: TrainConfig  # target is set per model file
    prune_from: str = ""  # name of the trained network this one prunes
    # Settings of one target's network that differ from cfg's, e.g. {"ms": {"hidden": 4}}.
    per_target: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def config(self, target: str, restarts: int | None = None) -> TrainConfig:
        """The settings of this estimator's ``target`` network (``restarts``: if not 6)."""
        cfg = replace(self.cfg, target=target, **self.per_target.get(target, {}))
        if restarts is not None:
            cfg = replace(cfg, lm=replace(cfg.lm, restarts=restarts))
        return cfg


# Ideal sensors: eq. 10's six samples (in difference form, the same information).
_CLEAN = TrainConfig(arch="ff", hidden=8, window=3, form="diff")
# Quantised speed and noisy torque: eight Laguerre filters per signal summarise ~30 ms of
# history; 3 hidden units keep FF at 55 weights (6-8-1 has 65) and CF at 71 (as CF
# 6-8-1). Pole and size were chosen on the validation error of the training run.
_RIG = TrainConfig(arch="ff", hidden=3, window=8, form="laguerre", pole=0.8)
_RIG_CF = replace(_RIG, arch="cf", pole=0.85)

SHIPPED: dict[str, TrainConfig] = {"clean": _CLEAN, "rig": _RIG}
CF: dict[str, TrainConfig] = {"clean": replace(_CLEAN, arch="cf"), "rig": _RIG_CF}


def recipes(preset: str) -> list[Recipe]:
    """The estimators of one preset's set, in the order they are made."""
    base = SHIPPED[preset]
    return [
        Recipe("nn_ff", base),
        Recipe("nn_cf", CF[preset]),
        Recipe("linear", replace(base, arch="linear")),
        Recipe("nn_ff_opt", base, prune_from="nn_ff"),
    ]


# Randomised plants of the robust set: factors of the rig's nominal value. T2 and Tc are
# drawn log-uniformly (a halved and a doubled inertia are equally far from nominal), the
# others uniformly; T2 is stratified over the runs so that both ends are always covered,
# and the range reaches past the [0.5, 2]x that the set is judged on. The motor side
# (Tc, motor friction) is drawn narrowly on purpose: ms = me - T1 dw1/dt - motor friction
# (eq. 1) and w1 - w2 = Tc dms/dt (eq. 3) tie both estimates to it directly, so a wide
# spread there is error the network cannot remove at any T2 (docs/robustness.md).
ROBUST_RANGES: dict[str, tuple[float, float]] = {
    "T2": (0.4, 2.5), "Tc": (0.95, 1.05), "eps": (0.8, 1.2),
    "mf1_c": (0.9, 1.1), "mf1_v": (0.9, 1.1), "mf2_c": (0.5, 1.5), "mf2_v": (0.5, 1.5)}
_LOG_DRAWN = ("T2", "Tc")
ROBUST_RUNS = 8  # training runs: the nominal plant and ROBUST_RUNS - 1 drawn ones
ROBUST_SEED = 7
# Training-input noise of the robust load-speed networks [p.u.]: about half a quantisation
# step of the 36000 ppr speed (0.00115 p.u. at Ts = 1 ms) and five times the torque noise.
ROBUST_DITHER_W1 = 0.0005
ROBUST_DITHER_ME = 0.01


def robust_plants(runs: int = ROBUST_RUNS, seed: int = ROBUST_SEED) -> list[dict[str, float]]:
    """The factors on the nominal plant of each robust training run (run 0 is nominal)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    drawn = runs - 1
    # One stratum of log T2 per drawn run, in a shuffled order.
    strata = rng.permutation(drawn)
    out: list[dict[str, float]] = [{name: 1.0 for name in ROBUST_RANGES}]
    for i in range(drawn):
        f: dict[str, float] = {}
        for name, (lo, hi) in ROBUST_RANGES.items():
            u = (strata[i] + rng.random()) / drawn if name == "T2" else rng.random()
            if name in _LOG_DRAWN:
                f[name] = float(np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))))
            else:
                f[name] = float(lo + u * (hi - lo))
        out.append(f)
    return out


def robust_recipes() -> list[Recipe]:
    """The estimators of the robust set: the rig's input designs, more hidden units.

    With 3 hidden units (the nominal set's size) a network trained over the randomised
    plants was about twice as far off at the nominal point as the nominal network: one
    near-linear filter cannot fit every inertia. 8 units give it room to adapt; for CF's
    shaft torque 4 did better on the unseen ``testing`` run. The load-speed networks are
    trained on dithered inputs: fed back, an undithered one made the torque chatter
    (docs/robustness.md).
    """
    w2 = {"w2": {"dither_w1": ROBUST_DITHER_W1, "dither_me": ROBUST_DITHER_ME}}
    return [Recipe("nn_ff_robust", replace(_RIG, hidden=8), per_target=w2),
            Recipe("nn_cf_robust", replace(_RIG_CF, hidden=8),
                   per_target={**w2, "ms": {"hidden": 4}})]


# nn_plus (set rig_plus): trained on random profiles (twomass_common.profiles) of the kinds
# below only. The held-out suite (twomass_common.heldout) tests what this spec leaves out:
# triangle waves, low-speed holds, the tuning w0 = 30 / xi = 0.5, sine references and
# sinusoidal loads (the generator draws neither of the last two at all).
PLUS_PROFILES = ProfileSpec(kinds=("step", "ramp", "reversal"),
                            tunings=tuple(t for t in TUNINGS if t != (30.0, 0.5)))
PLUS_RUNS = 12  # training runs, one random profile each
PLUS_SEED = 1000  # run i draws its profile from seed PLUS_SEED + i
# Every other run is on the nominal rig, the others on plants drawn as the robust set's
# (ROBUST_RANGES, T2 stratified), so that the set is flat over T2 and close to the best
# a nominal network does at x1.
_PLUS_PLANT_SEED = 17
# The observer form: eight Laguerre filters per signal (CF's pole) and the estimates of
# three steady-state Kalman filters of the rig (kalman's settings), with T2 x0.5, x1 and
# x2 in their models, so that a load off the nominal one is bracketed; trained towards
# eq. 12's absolute error (loss mae). One start and 120 epochs before the reweighted
# rounds: the time of the whole set stays at minutes on two workers.
_PLUS = TrainConfig(arch="cf", hidden=8, window=8, form="observer", pole=0.85,
                    observer="rig", observer_T2="0.5,1,2", loss="mae",
                    lm=LMConfig(epochs=120, restarts=1))


def plus_plants(runs: int = PLUS_RUNS) -> list[dict[str, float]]:
    """The factors on the nominal plant of each nn_plus training run (even runs nominal)."""
    drawn = iter(robust_plants(runs // 2 + 1, _PLUS_PLANT_SEED)[1:])
    nominal = {name: 1.0 for name in ROBUST_RANGES}
    return [dict(nominal) if i % 2 == 0 else next(drawn) for i in range(runs)]


def plus_recipes() -> list[Recipe]:
    """The estimator of the rig_plus set; its load-speed network on dithered inputs."""
    w2 = {"w2": {"dither_w1": ROBUST_DITHER_W1, "dither_me": ROBUST_DITHER_ME}}
    return [Recipe("nn_plus", _PLUS, per_target=w2)]
