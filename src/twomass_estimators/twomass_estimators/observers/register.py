"""Entries of ``kalman``, ``kalman_adaptive`` and ``luenberger`` (entry points in setup.py)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twomass_common.config import load_yaml_mapping, override
from twomass_estimators import registry
from twomass_estimators.observers.linear import model_defaults

# Each observer's module is imported by its own functions only: the Kalman filters'
# filterpy (with the scipy.stats and scipy.ndimage its package imports) costs a process
# about 1 s, which a started luenberger has no use for.
if TYPE_CHECKING:
    from twomass_estimators.observers.kalman import KalmanConfig, KalmanEstimator
    from twomass_estimators.observers.kalman_adaptive import (
        KalmanAdaptiveConfig,
        KalmanAdaptiveEstimator,
    )
    from twomass_estimators.observers.luenberger import LuenbergerConfig, LuenbergerEstimator

__all__ = ["KALMAN", "KALMAN_ADAPTIVE", "LUENBERGER", "kalman", "kalman_adaptive",
           "kalman_adaptive_config", "kalman_config", "luenberger", "luenberger_config"]

# Tuned settings per plant preset, applied over the model defaults of that preset
# (docs/estimators-model-based.md: how they were found). Presets not listed use the
# config class defaults, which are the rig's (quantised encoder speed).
# With an exact speed sensor (clean, ideal) w1 is trusted almost fully: tiny R, fast poles.
_EXACT_W1_KALMAN = {"q_w1": 1e-12, "q_w2": 1e-5, "q_ms": 1e-6, "q_mL": 1e-2, "r": 1e-12}
_EXACT_W1_POLES = {"p1": -135.0, "p2": -1500.0, "p3": -2300.0, "p4": -3500.0}
KALMAN_TUNED: dict[str, dict[str, float]] = {"clean": _EXACT_W1_KALMAN,
                                             "ideal": _EXACT_W1_KALMAN}
# The adaptive filter tracks T2 only where w1 is quantised enough to need a model at
# all; with an exact w1 it takes the exact-sensor noise settings of the linear filter.
KALMAN_ADAPTIVE_TUNED: dict[str, dict[str, float]] = {"clean": _EXACT_W1_KALMAN,
                                                      "ideal": _EXACT_W1_KALMAN}
LUENBERGER_TUNED: dict[str, dict[str, float]] = {"clean": _EXACT_W1_POLES,
                                                 "ideal": _EXACT_W1_POLES}


def _options(name: str, model: str | None, options: Mapping[str, Any]) -> dict[str, Any]:
    """Options from a YAML file given as ``model`` (a mapping of fields), then ``options``."""
    out: dict[str, Any] = {}
    if model is not None:
        # A model folder (train-all --params --out DIR) holds one file per observer.
        folder = Path(model)
        if folder.is_dir():
            model = str(folder / f"{name}.yaml")
        out.update(load_yaml_mapping(model, f"{name} parameter file"))
    out.update(options)
    return out


def kalman_config(preset: str = "rig", **options: Any) -> KalmanConfig:
    """The Kalman filter settings for a plant preset, with ``options`` overriding fields."""
    from twomass_estimators.observers.kalman import KalmanConfig

    values = {**model_defaults(preset), **KALMAN_TUNED.get(preset, {}), **options}
    cfg = override(KalmanConfig(), values, "kalman")
    cfg.check("kalman")
    return cfg


def kalman_adaptive_config(preset: str = "rig", **options: Any) -> KalmanAdaptiveConfig:
    """The adaptive (T2-estimating) Kalman filter settings for a plant preset."""
    from twomass_estimators.observers.kalman_adaptive import KalmanAdaptiveConfig

    values = {**model_defaults(preset), **KALMAN_ADAPTIVE_TUNED.get(preset, {}), **options}
    cfg = override(KalmanAdaptiveConfig(), values, "kalman_adaptive")
    cfg.check("kalman_adaptive")
    return cfg


def luenberger_config(preset: str = "rig", **options: Any) -> LuenbergerConfig:
    """The Luenberger observer settings for a plant preset, ``options`` overriding fields."""
    from twomass_estimators.observers.luenberger import LuenbergerConfig

    values = {**model_defaults(preset), **LUENBERGER_TUNED.get(preset, {}), **options}
    cfg = override(LuenbergerConfig(), values, "luenberger")
    cfg.check("luenberger")
    return cfg


def kalman(*, preset: str = "rig", model: str | None = None,
           **options: Any) -> KalmanEstimator:
    """Factory of ``kalman``; ``model`` may name a YAML file of KalmanConfig fields."""
    from twomass_estimators.observers.kalman import KalmanEstimator

    return KalmanEstimator(kalman_config(preset, **_options("kalman", model, options)))


def kalman_adaptive(*, preset: str = "rig", model: str | None = None,
                    **options: Any) -> KalmanAdaptiveEstimator:
    """Factory of ``kalman_adaptive``; ``model`` may name a YAML file of its config fields."""
    from twomass_estimators.observers.kalman_adaptive import KalmanAdaptiveEstimator

    return KalmanAdaptiveEstimator(
        kalman_adaptive_config(preset, **_options("kalman_adaptive", model, options)))


def luenberger(*, preset: str = "rig", model: str | None = None,
               **options: Any) -> LuenbergerEstimator:
    """Factory of ``luenberger``; ``model`` may name a YAML file of LuenbergerConfig fields."""
    from twomass_estimators.observers.luenberger import LuenbergerEstimator

    return LuenbergerEstimator(
        luenberger_config(preset, **_options("luenberger", model, options)))


def _kalman_defaults(*, preset: str = "rig", model: str | None = None) -> KalmanConfig:
    return kalman_config(preset, **_options("kalman", model, {}))


def _kalman_adaptive_defaults(*, preset: str = "rig",
                              model: str | None = None) -> KalmanAdaptiveConfig:
    return kalman_adaptive_config(preset, **_options("kalman_adaptive", model, {}))


def _luenberger_defaults(*, preset: str = "rig",
                         model: str | None = None) -> LuenbergerConfig:
    return luenberger_config(preset, **_options("luenberger", model, {}))


KALMAN = registry.Entry(kalman, config=_kalman_defaults)
KALMAN_ADAPTIVE = registry.Entry(kalman_adaptive, config=_kalman_adaptive_defaults)
LUENBERGER = registry.Entry(luenberger, config=_luenberger_defaults)
