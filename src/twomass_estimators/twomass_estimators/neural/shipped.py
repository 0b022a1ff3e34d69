"""The shipped model sets: which network, input design and settings each name uses.

``twomass train-all`` follows this table for every measurement preset; the model files
record the same settings, so a shipped file says how it was made.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from twomass_estimators.neural.train import TrainConfig

__all__ = ["CF", "PRESETS", "SHIPPED", "Recipe", "recipes"]

PRESETS = ("clean", "rig")


@dataclass(frozen=True)
class Recipe:
    """How to make one shipped estimator: train settings, and whether to prune it."""

    name: str
    cfg: TrainConfig  # target is set per model file
    prune_from: str = ""  # name of the trained network this one prunes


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
