"""Strict YAML and JSON parsing for the files and values a user gives (docs/files.md).

What the standard loaders let through and this refuses, each as one line:

- YAML aliases (``*name``): a few lines of them expand to gigabytes ("billion laughs");
  no file of this project needs them;
- a YAML document of more than ``MAX_YAML_NODES`` values: each value costs microseconds
  and bytes of Python objects, so a 16 MiB file of small values would take a minute;
- a key given twice in one mapping or object (the loaders keep the last one silently);
- JSON integers of more than ``MAX_INT_DIGITS`` digits (Python's int would take them,
  then overflow or fail when they meet a float).

YAML follows 1.2 for numbers: ``1e-3`` is a float, as a user means it, not a text.
Values quoted into messages go through ``shorten``, so a huge value is never printed.
"""

from __future__ import annotations

import functools
import json
import re
import reprlib
from json import decoder as _jdec_typed
from json import scanner as _jscan
from typing import Any

_jdec: Any = _jdec_typed  # its JSONObject, WHITESPACE and scanstring are not in typeshed

__all__ = ["MAX_INT_DIGITS", "MAX_YAML_NODES", "StrictLoadError", "parse_json", "parse_yaml",
           "shorten"]

MAX_YAML_NODES = 100_000  # values in one YAML file: 10,000 points of two signals are 60,000
MAX_INT_DIGITS = 40  # far beyond any count or seed here; a float has 17 significant digits

_SHORT = reprlib.Repr()
_SHORT.maxstring = 60
_SHORT.maxother = 60
_SHORT.maxlist = _SHORT.maxtuple = _SHORT.maxdict = 6
_SHORT.maxlevel = 3


def shorten(value: Any) -> str:
    """``repr(value)``, cut to a readable length (a message quotes it, never all of it)."""
    return _SHORT.repr(value)


class StrictLoadError(ValueError):
    """A construct the strict loaders refuse; the message says which and where."""


_FLOAT_12 = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X)

@functools.cache
def _loader() -> Any:
    """PyYAML's safe loader without aliases or repeated keys, with YAML 1.2 floats."""
    import yaml  # here, not at the top: most runs never parse YAML and it costs start-up
    from yaml.composer import Composer
    from yaml.events import AliasEvent

    base: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's parser when present

    # PyYAML's composer over libyaml's events: it can count nodes and stop early, where
    # libyaml's own composer builds the whole document first.
    class StrictLoader(Composer, base):  # type: ignore[misc,valid-type]
        def __init__(self, stream: str) -> None:
            base.__init__(self, stream)
            Composer.__init__(self)
            self.nodes = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(AliasEvent):
                line = self.peek_event().start_mark.line + 1
                raise StrictLoadError(f"YAML alias at line {line}: aliases are not allowed")
            self.nodes += 1
            if self.nodes > MAX_YAML_NODES:
                line = self.peek_event().start_mark.line + 1
                raise StrictLoadError(f"more than {MAX_YAML_NODES} values (at line {line}); "
                                      "expected a smaller file")
            return super().compose_node(parent, index)

        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            seen: dict[tuple[str, str], int] = {}
            for key_node, _ in node.value:
                if isinstance(key_node, yaml.ScalarNode):
                    key = (key_node.tag, key_node.value)
                    line = key_node.start_mark.line + 1
                    if key in seen:
                        raise StrictLoadError(f"key {shorten(key_node.value)} given twice "
                                              f"(lines {seen[key]} and {line})")
                    seen[key] = line
            return super().construct_mapping(node, deep)

    StrictLoader.yaml_implicit_resolvers = {
        first: [r for r in resolvers if r[0] != "tag:yaml.org,2002:float"]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12,
                                       list("-+0123456789."))
    return StrictLoader


def parse_yaml(text: str) -> Any:
    """Parse YAML text strictly; ``yaml.YAMLError`` or ``StrictLoadError`` when refused."""
    loader = _loader()(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def _line(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def _big_int(digits: str) -> int:
    if len(digits.lstrip("-")) > MAX_INT_DIGITS:
        raise StrictLoadError(f"integer of {len(digits.lstrip('-'))} digits (expected at "
                              f"most {MAX_INT_DIGITS})")
    return int(digits)


def _pairs_unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        raise _Duplicate
    return out


class _Duplicate(Exception):
    """A repeated key: the slow parse that finds its lines comes next."""


def _locating_decoder(text: str) -> json.JSONDecoder:
    """A pure-Python decoder that names a repeated key and its two lines."""
    dec = json.JSONDecoder(parse_int=_big_int)

    def parse_object(s_and_end: tuple[str, int], strict: bool, scan_once: Any,
                     object_hook: Any, object_pairs_hook: Any,
                     memo: Any = None) -> tuple[dict[str, Any], int]:
        s, start = s_and_end
        pairs, end = _jdec.JSONObject(s_and_end, strict, scan_once, None, list, memo)
        keys = [k for k, _ in pairs]
        if len(set(keys)) == len(keys):
            return dict(pairs), end
        # Walk the (valid) object once more for the places of its keys.
        where: dict[str, int] = {}
        pos = start
        ws = _jdec.WHITESPACE.match
        while True:
            pos = ws(s, pos).end()
            if s[pos] == "}":
                break
            key, pos = _jdec.scanstring(s, pos + 1, strict)
            line = _line(s, pos)
            if key in where:
                raise StrictLoadError(f"key {shorten(key)} given twice (lines {where[key]} "
                                      f"and {line})")
            where[key] = line
            pos = ws(s, pos).end() + 1  # the colon
            pos = ws(s, pos).end()
            _, pos = scan_once(s, pos)
            pos = ws(s, pos).end()
            if s[pos] == ",":
                pos += 1
        raise StrictLoadError("a key given twice")  # not reached: keys were repeated

    dec.parse_object = parse_object  # type: ignore[attr-defined]
    dec.scan_once = _jscan.py_make_scanner(dec)  # type: ignore[attr-defined]
    return dec


def parse_json(text: str) -> Any:
    """Parse JSON text strictly: ``json.JSONDecodeError`` or ``StrictLoadError`` when refused."""
    try:
        return json.loads(text, object_pairs_hook=_pairs_unique, parse_int=_big_int)
    except _Duplicate:
        return _locating_decoder(text).decode(text)
