"""``twomass scenario random`` and ``heldout``: files the scenario loader reads; bad args."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import one_line_error, run_cli
from twomass_common import scenarios
from twomass_common.heldout import HELD_OUT
from twomass_common.profiles import draw


def test_random_writes_a_loadable_seeded_file(tmp_path: Path) -> None:
    """The file loads with the normal loader, equals the generator's draw, and repeats."""
    out = tmp_path / "r3.yaml"
    proc = run_cli("scenario", "random", "--seed", "3", "--out", str(out), check=True)
    assert "random_3" in proc.stdout and "w0 =" in proc.stdout
    assert scenarios.load(str(out)) == draw(3).scenario
    again = tmp_path / "again.yaml"
    run_cli("scenario", "random", "--seed", "3", "--out", str(again), check=True)
    assert again.read_bytes() == out.read_bytes()


def test_random_refuses_an_existing_file_unless_forced(tmp_path: Path) -> None:
    """--out that exists: one line, the file untouched; --force replaces it."""
    out = tmp_path / "r.yaml"
    out.write_text("keep")
    one_line_error(run_cli("scenario", "random", "--seed", "1", "--out", str(out)),
                   "already exists", "--force")
    assert out.read_text() == "keep"
    run_cli("scenario", "random", "--seed", "1", "--out", str(out), "--force", check=True)
    assert scenarios.load(str(out)).name == "random_1"


def test_random_kinds_and_loads_options(tmp_path: Path) -> None:
    """--kinds, --loads and --duration shape the draw."""
    out = tmp_path / "t.yaml"
    run_cli("scenario", "random", "--seed", "2", "--kinds", "triangle", "--loads", "passive",
            "--duration", "4", "--out", str(out), check=True)
    s = scenarios.load(str(out))
    assert s.load == "passive" and s.duration == 4.0


OUT = "OUT"  # replaced by a file in tmp_path


@pytest.mark.parametrize(("args", "words"), [
    (["--seed", "-1", "--out", OUT], "--seed"), (["--seed", "abc", "--out", OUT], "--seed"),
    (["--out", OUT], "--seed: missing"),
    (["--seed", "1", "--kinds", "zigzag", "--out", OUT], "--kinds"),
    (["--seed", "1", "--loads", "heavy", "--out", OUT], "--loads"),
    (["--seed", "1", "--duration", "nan", "--out", OUT], "--duration"),
    (["--seed", "1", "--out", "x.txt"], ".yaml"),
    (["--seed", "1"], "--out: missing")])
def test_random_bad_args_are_one_line(args: list[str], words: str, tmp_path: Path) -> None:
    """Each bad argument: one line naming it, exit code 2, no file written."""
    out = tmp_path / "r.yaml"
    one_line_error(run_cli("scenario", "random", *[str(out) if a == OUT else a
                                                   for a in args]), words)
    assert not out.exists()


def test_heldout_writes_each_profile(tmp_path: Path) -> None:
    """scenario heldout NAME: the suite's profile as a file; an unknown name is one line."""
    out = tmp_path / "low.yaml"
    run_cli("scenario", "heldout", "low_speed", "--out", str(out), check=True)
    assert scenarios.load(str(out)) == HELD_OUT["low_speed"].build()
    one_line_error(run_cli("scenario", "heldout", "nosuch", "--out", str(out)),
                   "held-out profile", "triangle")
