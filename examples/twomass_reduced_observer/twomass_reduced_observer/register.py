"""The registry entry of ``reduced_observer`` (named by the entry point in setup.py)."""

from __future__ import annotations

from typing import Any

from twomass_common.config import load_yaml_mapping, override
from twomass_estimators import registry
from twomass_estimators.observers.linear import model_defaults
from twomass_reduced_observer.observer import ReducedObserver, ReducedObserverConfig

__all__ = ["REDUCED_OBSERVER", "TUNED", "reduced_observer", "reduced_observer_config"]

# Poles per plant preset over the model defaults of that preset (README.md: how they were
# chosen). Presets not listed use the config class defaults, which suit the rig's
# quantised encoder speed. With an exact speed sensor the poles can be much faster.
_EXACT_W1_POLES = {"p1": -150.0, "p2": -1500.0, "p3": -5000.0}
TUNED: dict[str, dict[str, float]] = {"clean": _EXACT_W1_POLES, "ideal": _EXACT_W1_POLES}


def _values(preset: str, model: str | None, options: dict[str, Any]) -> dict[str, Any]:
    """Preset model, tuned poles, a YAML file of fields given as ``model``, then ``options``."""
    values = {**model_defaults(preset), **TUNED.get(preset, {})}
    if model is not None:
        values.update(load_yaml_mapping(model, "reduced_observer parameter file"))
    values.update(options)
    return values


def reduced_observer_config(*, preset: str = "rig", model: str | None = None,
                            **options: Any) -> ReducedObserverConfig:
    """The settings for a plant preset; the estimator node declares each field as a parameter."""
    cfg = override(ReducedObserverConfig(), _values(preset, model, options),
                   "reduced_observer")
    cfg.check("reduced_observer")
    return cfg


def reduced_observer(*, preset: str = "rig", model: str | None = None,
                     **options: Any) -> ReducedObserver:
    """Factory of ``reduced_observer``; ``options`` override fields of its config."""
    return ReducedObserver(reduced_observer_config(preset=preset, model=model, **options))


REDUCED_OBSERVER = registry.Entry(reduced_observer, config=reduced_observer_config)
