"""Every ``twomass COMMAND --help`` ends with copy-paste examples."""

from __future__ import annotations

import argparse
import re

import pytest

from tests.conftest import run_cli
from twomass_cli.main import build_parser

# "examples:", "example:" or "examples (on a running graph):" on a line of its own.
SECTION = re.compile(r"\n(examples?(?: \([^\n]*\))?):\n")


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
              ) -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every command and subcommand of the parser tree, parents before children."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append(((*path, name), sub))
                out += _commands(sub, (*path, name))
    return out


COMMANDS = _commands(build_parser())


def test_the_walk_finds_every_verb() -> None:
    """The walk reaches the groups' verbs (bag play, param set), not only the top level."""
    names = {" ".join(p) for p, _ in COMMANDS}
    assert {"simulate", "launch", "bag", "bag play", "bag record", "param set", "topic hz",
            "train", "prune", "evaluate", "experiment", "demo", "report"} <= names


@pytest.mark.parametrize("path", [p for p, _ in COMMANDS], ids=" ".join)
def test_help_has_examples(path: tuple[str, ...]) -> None:
    """``twomass PATH --help`` has an examples section of ``twomass`` command lines."""
    parser = dict(COMMANDS)[path]
    text = parser.format_help()
    found = SECTION.search(text)
    assert found is not None, f"twomass {' '.join(path)} --help has no examples"
    section = text[found.end():]
    lines = [x.strip() for x in section.splitlines() if x.strip()]
    assert lines and lines[0].startswith("twomass "), section
    # Each example names this very command (a copy-paste line, not another command's).
    assert any(x.startswith("twomass " + " ".join(path)) for x in lines), section
    # Kept as written: argparse's re-wrapping would join the lines into one paragraph.
    assert isinstance(parser.formatter_class(prog="x"), argparse.RawDescriptionHelpFormatter)


def test_help_as_a_user_sees_it() -> None:
    """The installed ``twomass`` prints the examples and exits 0."""
    proc = run_cli("bag", "play", "--help", check=True)
    assert "examples:\n  twomass bag play run1 --clock" in proc.stdout
