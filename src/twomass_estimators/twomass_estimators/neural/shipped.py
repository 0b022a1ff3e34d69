"""The shipped model sets: which network, input design and settings each name uses.

``twomass train-all`` follows this table for every measurement preset; the model files
record the same settings, so a shipped file says how it was made.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from twomass_estimators.neural.train import TrainConfig

__all__ = ["PRESETS", "SHIPPED", "Recipe", "recipes"]

PRESETS = ("clean", "rig")


@dataclass(frozen=True)
class Recipe:
    """How to make one shipped estimator: train settings, and whether to prune it."""

    name: str
    cfg: TrainConfig  # target is set per model file
    prune_from: str = ""  # name of the trained network this one prunes


# Ideal sensors: eq. 10's six samples (in difference form, the same information).
_CLEAN = TrainConfig(arch="ff", hidden=8, window=3, form="diff")
# Quantised speed and noisy torque: six Laguerre filters per signal summarise ~30 ms of
# history; 4 hidden units keep the network at 57 weights (6-8-1 has 65).
_RIG = TrainConfig(arch="ff", hidden=4, window=6, form="laguerre", pole=0.85)

SHIPPED: dict[str, TrainConfig] = {"clean": _CLEAN, "rig": _RIG}


def recipes(preset: str) -> list[Recipe]:
    """The estimators of one preset's set, in the order they are made."""
    base = SHIPPED[preset]
    return [
        Recipe("nn_ff", base),
        Recipe("nn_cf", replace(base, arch="cf")),
        Recipe("linear", replace(base, arch="linear")),
        Recipe("nn_ff_opt", base, prune_from="nn_ff"),
    ]
