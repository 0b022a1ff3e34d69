"""Typed configs: one frozen dataclass per component, overridable by name.

Each field carries its documentation in ``metadata`` (``doc``, ``unit``, ``min``,
``max``); the CLI, the YAML parameter files and the ROS parameter declarations all read
that one place, so a range is checked the same way wherever a value comes from.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from twomass_common.errors import ConfigError
from twomass_common.files import read_input
from twomass_common.loading import StrictLoadError, parse_yaml, shorten

__all__ = [
    "describe",
    "load_yaml_mapping",
    "override",
    "param",
    "parse_assignments",
    "to_dict",
    "validate",
]

C = TypeVar("C")
_NONFINITE = ("inf", "infinity", "nan")


def param(default: Any, doc: str, *, unit: str = "", lo: float | None = None,
          hi: float | None = None, lo_open: bool = False) -> Any:
    """Declare a config field with its documentation and allowed range."""
    return dataclasses.field(
        default=default,
        metadata={"doc": doc, "unit": unit, "min": lo, "max": hi, "lo_open": lo_open},
    )


def describe(cls: type) -> dict[str, dict[str, Any]]:
    """Return name -> {default, doc, unit, min, max, type} for every field of a config class."""
    out: dict[str, dict[str, Any]] = {}
    for f in dataclasses.fields(cls):
        md = dict(f.metadata)
        md["default"] = f.default
        md["type"] = type(f.default)
        out[f.name] = md
    return out


def _coerce(section: str, name: str, value: Any, default: Any) -> Any:
    """Convert ``value`` to the type of ``default`` or raise a one-line ConfigError."""
    want = type(default)
    try:
        if want is bool:
            if isinstance(value, str):
                low = value.strip().lower()
                if low in ("true", "1", "yes", "on"):
                    return True
                if low in ("false", "0", "no", "off"):
                    return False
                raise ValueError(value)
            if isinstance(value, bool) or (isinstance(value, int) and value in (0, 1)):
                return bool(value)
            raise ValueError(value)
        if want is int:
            if isinstance(value, (bool, str)):
                raise ValueError(value)
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
        if want is float:
            if isinstance(value, bool):
                raise ValueError(value)
            # A text is not a number even when it reads as one (``T1: "0.2"`` is quoted);
            # but ``inf`` and ``nan`` are how people write what YAML spells ``.inf``, and
            # the range check then names them.
            if isinstance(value, str) and value.strip().lower().lstrip("+-") not in _NONFINITE:
                raise ValueError(value)
            return float(value)
        if want is str:
            if isinstance(value, (Mapping, list, tuple, set)):
                raise ValueError(value)
            return str(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(
            f"parameter '{section}.{name}' = {shorten(value)}: expected a {want.__name__}"
        ) from None
    return value


def validate(cfg: Any, section: str) -> None:
    """Check every field of ``cfg`` against its declared range; NaN is never allowed."""
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        if isinstance(v, float) and math.isnan(v):
            raise ConfigError(f"parameter '{section}.{f.name}' is NaN: expected a number")
        lo, hi = f.metadata.get("min"), f.metadata.get("max")
        unit = f.metadata.get("unit", "")
        u = f" {unit}" if unit else ""
        if lo is not None:
            bad = v <= lo if f.metadata.get("lo_open") else v < lo
            if bad:
                rel = ">" if f.metadata.get("lo_open") else ">="
                raise ConfigError(
                    f"parameter '{section}.{f.name}' = {v}{u}: expected {rel} {lo}{u}"
                )
        if hi is not None and v > hi:
            raise ConfigError(f"parameter '{section}.{f.name}' = {v}{u}: expected <= {hi}{u}")


def override(cfg: C, values: Mapping[str, Any], section: str) -> C:
    """Return ``cfg`` with the named fields replaced, type-checked and range-checked."""
    names = {f.name: f for f in dataclasses.fields(cfg)}  # type: ignore[arg-type]
    changes: dict[str, Any] = {}
    for key, value in values.items():
        if key not in names:
            known = ", ".join(sorted(names))
            raise ConfigError(f"unknown parameter '{section}.{shorten(key)[1:-1]}' (expected one "
                              f"of: {known})")
        changes[key] = _coerce(section, key, value, names[key].default)
    out = dataclasses.replace(cfg, **changes)  # type: ignore[type-var]
    validate(out, section)
    return out


def to_dict(cfg: Any) -> dict[str, Any]:
    """Return the fields of a config as a plain dict (for run records and model files)."""
    return dataclasses.asdict(cfg)


def parse_assignments(items: list[str]) -> dict[str, dict[str, Any]]:
    """Parse ``section.name=value`` strings into {section: {name: value}}; values as YAML."""
    import yaml

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not section or not name:
            raise ConfigError(
                f"--set {shorten(item)}: expected SECTION.NAME=VALUE, e.g. plant.eps=0.03"
            )
        try:
            value = parse_yaml(raw)
        except StrictLoadError as exc:
            raise ConfigError(f"--set {shorten(item)}: {exc}") from None
        except (yaml.YAMLError, RecursionError):
            value = raw
        out.setdefault(section, {})[name] = raw if value is None else value
    return out


def load_yaml_mapping(path: str | Path, what: str) -> dict[str, Any]:
    """Read a YAML file that must hold a mapping; any problem is one ConfigError line.

    The file must be a regular file of at most 16 MiB, without aliases or repeated keys
    (``twomass_common.files``, ``twomass_common.loading``).
    """
    import yaml

    p = Path(path)
    text = read_input(p, what)
    try:
        data = parse_yaml(text)
    except StrictLoadError as exc:
        raise ConfigError(f"{what} {str(p)!r}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{what} {str(p)!r}: malformed YAML{where}") from None
    except RecursionError:
        raise ConfigError(f"{what} {str(p)!r}: nested too deeply") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{what} {str(p)!r}: expected a YAML mapping at the top level")
    return data
