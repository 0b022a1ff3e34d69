"""Strict YAML and JSON: no aliases, no repeated keys, bounded sizes, short messages."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from tests.conftest import run_cli
from twomass_common import scenarios
from twomass_common.config import load_yaml_mapping, override, parse_assignments
from twomass_common.errors import ConfigError, ScenarioError
from twomass_common.loading import (
    MAX_YAML_NODES,
    StrictLoadError,
    parse_json,
    parse_yaml,
    shorten,
)
from twomass_plant.params import PlantParams

BOMB = ("a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
        "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c]\n"
        "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: &f [*e, *e, *e, *e, *e, *e, *e, *e]\n"
        "duration: [*f, *f, *f, *f, *f, *f, *f, *f, *f]\n")


def test_yaml_numbers_as_people_write_them() -> None:
    """1e-3 is a float (YAML 1.2), a quoted "0.2" stays a text."""
    assert parse_yaml("a: 1e-3\nb: 2\nc: '0.2'\nd: .inf") == {"a": 0.001, "b": 2, "c": "0.2",
                                                             "d": float("inf")}


def test_yaml_aliases_are_refused() -> None:
    """A billion-laughs document is refused at its first alias, at once."""
    t0 = time.monotonic()
    with pytest.raises(StrictLoadError, match="alias at line 2"):
        parse_yaml(BOMB)
    assert time.monotonic() - t0 < 1.0


def test_repeated_keys_name_the_key_and_both_lines() -> None:
    """A key given twice in YAML or JSON: refused, with the key and both lines."""
    with pytest.raises(StrictLoadError, match=r"key 'duration' given twice \(lines 1 and 3\)"):
        parse_yaml("duration: 1.0\nname: a\nduration: 5.0\n")
    with pytest.raises(StrictLoadError, match=r"key 'b2' given twice \(lines 3 and 4\)"):
        parse_json('{"weights": {\n "b1": [1],\n "b2": [0.5],\n "b2": [0.7]}}')
    assert parse_json('{"a": {"b": 1}, "c": {"b": 2}}') == {"a": {"b": 1}, "c": {"b": 2}}


def test_json_integers_are_bounded() -> None:
    """A 400-digit or 100000-digit integer is one line, not an overflow later."""
    for digits in (401, 100_000):
        with pytest.raises(StrictLoadError, match=f"integer of {digits} digits"):
            parse_json('{"version": 1' + "0" * (digits - 1) + "}")


def test_many_values_are_refused_quickly() -> None:
    """A document of more than MAX_YAML_NODES values is refused before it is all read."""
    text = "p: [" + ", ".join(["[0.0, 0.5]"] * 700_000) + "]\n"
    t0 = time.monotonic()
    with pytest.raises(StrictLoadError, match=f"more than {MAX_YAML_NODES} values"):
        parse_yaml(text)
    assert time.monotonic() - t0 < 15.0  # 0.9 s at a load of 7 on 2 cores; not a benchmark


def test_shorten_bounds_any_value() -> None:
    """A huge value is quoted in a few dozen characters."""
    assert len(shorten("x" * 10**6)) < 80
    assert len(shorten([[1] * 1000] * 1000)) < 200


def test_text_for_a_float_is_refused() -> None:
    """``T1: "0.2"`` is a text, not 0.2; inf still reaches the range check."""
    with pytest.raises(ConfigError, match=r"'plant\.T1' = '0\.2': expected a float"):
        override(PlantParams(), parse_yaml('T1: "0.2"'), "plant")
    with pytest.raises(ConfigError, match="expected a finite number"):
        override(PlantParams(), {"T1": "inf"}, "plant")
    assert override(PlantParams(), parse_yaml("T1: 2e-1"), "plant").T1 == 0.2


def test_set_values_are_strict() -> None:
    """--set with an alias or a huge text: one short line."""
    with pytest.raises(ConfigError, match="alias"):
        parse_assignments(["plant.T1=[&a [1], *a]"])
    with pytest.raises(ConfigError) as info:
        override(PlantParams(), parse_assignments(["plant.T1=" + "9" * 100_000 + "x"])["plant"],
                 "plant")
    assert len(str(info.value)) < 200


@pytest.mark.parametrize("what", ["scenario", "params", "graph"])
def test_bombs_and_duplicates_in_files_are_one_line(tmp_path: Path, what: str) -> None:
    """An alias bomb or a repeated key in a scenario, --params or graph file: exit 2 at once."""
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(BOMB)
    dup = tmp_path / "dup.yaml"
    dup.write_text("name: s\nduration: 1.0\nw_ref: {points: [[0.0, 0.0]]}\nduration: 5.0\n")
    opt = {"scenario": "--scenario", "params": "--params", "graph": "--graph"}[what]
    for f, words in ((bomb, "aliases are not allowed"), (dup, "'duration' given twice")):
        cmd = (["launch", "--graph", str(f)] if what == "graph"
               else ["simulate", opt, str(f), "--out", str(tmp_path / "b")])
        t0 = time.monotonic()
        proc = run_cli(*cmd)
        assert time.monotonic() - t0 < 30  # the CLI's start-up on a loaded machine
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0] and len(lines[0]) < 300, proc.stderr
        assert not (tmp_path / "b").exists()


def test_scenario_points_are_bounded(tmp_path: Path) -> None:
    """More than MAX_POINTS breakpoints in one signal: one line."""
    pts = [[i * 1e-4, 0.1] for i in range(scenarios.MAX_POINTS + 1)]
    f = tmp_path / "long.yaml"
    f.write_text(json.dumps({"duration": 2.0, "w_ref": {"points": pts}}))
    with pytest.raises(ScenarioError, match=f"expected at most {scenarios.MAX_POINTS}"):
        scenarios.load(str(f))
    with pytest.raises(ScenarioError, match="characters"):
        scenarios.from_mapping({"name": "n" * 1000, "duration": 1.0,
                                "w_ref": {"points": [[0, 0]]}}, "x.yaml")


def test_fifo_and_dev_zero_as_scenario(tmp_path: Path) -> None:
    """A FIFO or /dev/zero as a scenario or parameter file: refused, no waiting."""
    fifo = tmp_path / "fifo.yaml"
    import os

    os.mkfifo(fifo)
    for f in (str(fifo), "/dev/zero"):
        with pytest.raises(ScenarioError, match="not a regular file"):
            scenarios.load(f)
        with pytest.raises(ConfigError, match="not a regular file"):
            load_yaml_mapping(f, "parameter file")
