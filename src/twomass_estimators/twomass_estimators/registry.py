"""Estimators by name: what ``--feedback NAME``, ``--estimators`` and the nodes look up.

An estimator is found through the entry-point group ``twomass.estimators``: the
entry point's name is the estimator's name, its object an :class:`Entry` (or a bare
factory). The built-ins register this way too (this package's ``setup.py``), so a
pip-installed plug-in is found exactly like them, and a name's module is imported only
when that estimator is asked for. :func:`register` adds one in-process (tests).

A factory is ``(*, preset, model, **options) -> Estimator``; ``preset`` is the
measurement preset of the run, so that a network trained on that preset's
measurements is chosen unless a model file is given.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from twomass_common.errors import ConfigError
from twomass_estimators.base import Estimator

__all__ = ["GROUP", "ConfigFactory", "Entry", "Factory", "available", "config_of", "create",
           "origin", "preload", "register"]

GROUP = "twomass.estimators"
Factory = Callable[..., Estimator]
# (preset, model) -> the estimator's typed config dataclass, for estimators whose
# settings are one config (the node declares its fields as ROS parameters).
ConfigFactory = Callable[..., Any]


@dataclass(frozen=True)
class Entry:
    """What a name resolves to: how to build the estimator, and its config if it has one."""

    factory: Factory
    config: ConfigFactory | None = None


_LOADED: dict[str, Entry] = {}


def register(name: str, factory: Factory, *, config: ConfigFactory | None = None) -> None:
    """Make an estimator available under ``name`` in this process."""
    _LOADED[name] = Entry(factory, config)


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=GROUP)}


def _entry(name: str) -> Entry:
    if name in _LOADED:
        return _LOADED[name]
    eps = _entry_points()
    if name not in eps:
        raise ConfigError(f"unknown estimator {name!r} (expected one of: "
                          f"{', '.join(available()) or 'none'}; a plug-in registers under "
                          f"the entry-point group {GROUP!r})")
    obj = eps[name].load()
    entry = obj if isinstance(obj, Entry) else Entry(obj)
    if not callable(entry.factory):
        raise ConfigError(f"estimator {name!r} from {eps[name].value!r}: the entry point "
                          "is neither an Entry nor a factory")
    _LOADED[name] = entry
    return entry


def preload(name: str) -> None:
    """Import the code behind ``name`` now (its entry, and what its default config needs),
    so that creating it later imports little."""
    entry = _entry(name)
    if entry.config is not None:
        entry.config()


def available() -> list[str]:
    """Names of every estimator that can be created (built-in, plug-in, registered)."""
    return sorted({*_entry_points(), *_LOADED})


def origin(name: str) -> str:
    """Where ``name`` comes from: ``module:object`` of its entry point, or ``registered``."""
    ep = _entry_points().get(name)
    return ep.value if ep is not None else "registered"


def config_of(name: str, *, preset: str = "rig", model: str | None = None) -> Any | None:
    """The default config of estimator ``name`` for ``preset`` and ``model``, or None."""
    build = _entry(name).config
    return None if build is None else build(preset=preset, model=model)


def create(name: str, *, preset: str = "rig", model: str | None = None,
           **options: object) -> Estimator:
    """Create the estimator ``name`` for a run of measurement preset ``preset``."""
    return _entry(name).factory(preset=preset, model=model, **options)
