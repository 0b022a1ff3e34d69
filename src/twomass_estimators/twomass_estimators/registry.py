"""Estimators by name: what ``--feedback NAME``, ``--estimators`` and the nodes look up.

Each kind registers a factory ``(preset, plant_params) -> Estimator``; ``preset`` is the
measurement preset of the run, so that a network trained on that preset's
measurements is chosen unless a model file is given.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from twomass_common.errors import ConfigError
from twomass_estimators.base import Estimator

__all__ = ["ConfigFactory", "Factory", "available", "config_of", "create", "register"]

Factory = Callable[..., Estimator]
# (preset, model, **options) -> the estimator's typed config dataclass, for estimators
# whose settings are one config (the node declares its fields as ROS parameters).
ConfigFactory = Callable[..., Any]
_FACTORIES: dict[str, Factory] = {}
_CONFIGS: dict[str, ConfigFactory] = {}
_LOADED = False


def register(name: str, factory: Factory, *, config: ConfigFactory | None = None) -> None:
    """Make an estimator available under ``name`` (with its config builder, if it has one)."""
    _FACTORIES[name] = factory
    if config is not None:
        _CONFIGS[name] = config


def config_of(name: str, *, preset: str = "rig", model: str | None = None) -> Any | None:
    """The default config of estimator ``name`` for ``preset`` and ``model``, or None."""
    _load_builtin()
    build = _CONFIGS.get(name)
    return None if build is None else build(preset=preset, model=model)


def _load_builtin() -> None:
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    from twomass_estimators import builtin  # noqa: F401  (registers on import)


def available() -> list[str]:
    """Names of every estimator that can be created."""
    _load_builtin()
    return sorted(_FACTORIES)


def create(name: str, *, preset: str = "rig", model: str | None = None,
           **options: object) -> Estimator:
    """Create the estimator ``name`` for a run of measurement preset ``preset``."""
    _load_builtin()
    if name not in _FACTORIES:
        raise ConfigError(f"unknown estimator {name!r} (expected one of: "
                          f"{', '.join(sorted(_FACTORIES)) or 'none'})")
    return _FACTORIES[name](preset=preset, model=model, **options)
