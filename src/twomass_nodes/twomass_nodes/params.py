"""ROS parameters declared from a config dataclass's ``param()`` metadata.

One parameter per field, with the field's doc and unit as description and its range as
a FloatingPointRange/IntegerRange; every set (from ``-p``, ``--params-file`` or a
parameter client) goes through ``twomass_common.config.override``, so a value is
checked exactly as the CLI and the YAML files check it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from twomass_common.config import override
from twomass_common.errors import ConfigError, TwomassError

__all__ = ["ConfigParameters", "declare_value", "refuse_undeclared_overrides"]

C = TypeVar("C")

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def _descriptor(name: str, default: Any, doc: str, unit: str, lo: float | None,
                hi: float | None, read_only: bool) -> ParameterDescriptor:
    """Descriptor with description, type and range of one parameter."""
    desc = ParameterDescriptor(name=name, description=doc + (f" [{unit}]" if unit else ""),
                               read_only=read_only)
    if isinstance(default, bool):
        desc.type = ParameterType.PARAMETER_BOOL
    elif isinstance(default, int):
        desc.type = ParameterType.PARAMETER_INTEGER
        if lo is not None or hi is not None:
            desc.integer_range = [IntegerRange(
                from_value=int(lo) if lo is not None else -(2**63),
                to_value=int(hi) if hi is not None else 2**63 - 1, step=0)]
    elif isinstance(default, float):
        desc.type = ParameterType.PARAMETER_DOUBLE
        # A YAML ``45`` for a float field is an integer: accept it, coerce it in override().
        desc.dynamic_typing = True
        if lo is not None or hi is not None:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(lo) if lo is not None else -math.inf,
                to_value=float(hi) if hi is not None else math.inf, step=0.0)]
    else:
        desc.type = _TYPES.get(type(default), ParameterType.PARAMETER_NOT_SET)
    return desc


def _declare(node: Node, name: str, default: Any, desc: ParameterDescriptor) -> Any:
    """Declare one parameter; a bad override is a one-line ConfigError."""
    try:
        return node.declare_parameter(name, default, desc).value
    except (InvalidParameterValueException, InvalidParameterTypeException,
            ParameterException) as exc:
        reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"parameter '{node.get_name()}.{name}': {reason}") from None


def declare_value(node: Node, name: str, default: Any, doc: str, *,
                  choices: Sequence[str] | None = None, lo: float | None = None,
                  hi: float | None = None, unit: str = "", read_only: bool = False) -> Any:
    """Declare a parameter that is not part of a config dataclass; returns its value."""
    if choices:
        doc = f"{doc} (one of: {', '.join(choices)})"
    value = _declare(node, name, default,
                     _descriptor(name, default, doc, unit, lo, hi, read_only))
    if isinstance(default, float):
        # Declared with dynamic typing (a YAML 45 is an integer), so check the type here.
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or math.isnan(value):
            raise ConfigError(f"parameter '{node.get_name()}.{name}' = {value!r}: expected "
                              "a number")
        value = float(value)
        u = f" {unit}" if unit else ""
        if lo is not None and value < lo:
            raise ConfigError(f"parameter '{node.get_name()}.{name}' = {value}{u}: expected "
                              f">= {lo}{u}")
        if hi is not None and value > hi:
            raise ConfigError(f"parameter '{node.get_name()}.{name}' = {value}{u}: expected "
                              f"<= {hi}{u}")
    if choices and value not in choices:
        raise ConfigError(f"parameter '{node.get_name()}.{name}' = {value!r} (expected one "
                          f"of: {', '.join(choices)})")
    return value


def refuse_undeclared_overrides(node: Node) -> None:
    """After a node declared its parameters: any override (``-p``, ``--params-file``)
    of a name it does not declare is a one-line ConfigError naming the known ones.

    rclpy keeps such overrides aside and the node runs with its defaults; a typo such
    as ``w00:=45`` for ``w0`` would silently change nothing.
    """
    overrides = getattr(node, "_parameter_overrides", None) or {}
    unknown = sorted(name for name in overrides if not node.has_parameter(name))
    if unknown:
        known = ", ".join(sorted(node._parameters))
        more = f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else ""
        raise ConfigError(f"node '{node.get_fully_qualified_name()}' has no parameter "
                          f"'{unknown[0]}'{more} (expected one of: {known})")


class ConfigParameters(Generic[C]):
    """The fields of one config dataclass as node parameters, kept valid on every set."""

    def __init__(self, node: Node, cfg: C, section: str, *,
                 read_only: Sequence[str] | bool = ()) -> None:
        """Declare one parameter per field of ``cfg`` (its values as defaults)."""
        self.node = node
        self.section = section
        self._pending: C | None = None
        fields = dataclasses.fields(cfg)  # type: ignore[arg-type]
        self.names = {f.name for f in fields}
        # Checked before declaring, so an override from the command line is validated too.
        node.add_on_set_parameters_callback(self._check)
        self.cfg: C = cfg
        values: dict[str, Any] = {}
        for f in fields:
            md = f.metadata
            ro = read_only if isinstance(read_only, bool) else f.name in read_only
            desc = _descriptor(f.name, f.default if f.default is not dataclasses.MISSING
                               else getattr(cfg, f.name), md.get("doc", ""),
                               md.get("unit", ""), md.get("min"), md.get("max"), ro)
            values[f.name] = _declare(node, f.name, getattr(cfg, f.name), desc)
        self.cfg = override(cfg, values, section)
        self._pending = None

    def _check(self, params: list[Parameter]) -> SetParametersResult:
        """Validate the fields being set; reject the whole set with a one-line reason."""
        mine = {p.name: p.value for p in params if p.name in self.names}
        if not mine:
            return SetParametersResult(successful=True)
        base = self._pending if self._pending is not None else self.cfg
        try:
            new = override(base, mine, self.section)
        except TwomassError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if new != self.cfg:
            self._pending = new
        return SetParametersResult(successful=True)

    def take_change(self) -> C | None:
        """The config after the last accepted set, once, or None when nothing changed."""
        new = self._pending
        if new is None:
            return None
        self._pending = None
        self.cfg = new
        return new
