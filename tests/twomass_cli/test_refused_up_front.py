"""Bad CLI input is refused in one line before anything starts, and no half bag is left."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from tests.conftest import run_cli
from twomass_cli.main import main


def _one_line(proc: object) -> str:
    """The single stderr line of a refused command (exit code 2, no traceback)."""
    assert proc.returncode == 2, (proc.stdout, proc.stderr)  # type: ignore[attr-defined]
    err = proc.stderr  # type: ignore[attr-defined]
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twomass: error: "), err
    return str(lines[0])


def test_full_disk_in_simulate_leaves_no_bag(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """ENOSPC while the samples are written: one line, exit 2, and no partial bag."""
    from twomass_bags import mcapbulk

    real = mcapbulk.write_samples

    def fill_disk(*args: object) -> None:
        real(*args)  # type: ignore[arg-type]  # some data reached the file, then the disk filled
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(mcapbulk, "write_samples", fill_disk)
    out = tmp_path / "run.bag"
    code = main(["simulate", "--scenario", "step", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "disk is full" in err[0] and "run.bag" in err[0], err
    assert not out.exists()


def test_launch_rate_nan_is_refused_before_start(tmp_path: Path) -> None:
    """--rate nan used to start every node, then fail with exit 1."""
    line = _one_line(run_cli("launch", "--rate", "nan", "--scenario", "step"))
    assert "--rate nan" in line and ">= 0" in line
    line = _one_line(run_cli("launch", "--rate", "-1", "--scenario", "step"))
    assert "--rate -1" in line


def test_launch_record_into_missing_folder_is_refused(tmp_path: Path) -> None:
    """--record missing/dir/bag is refused before any node starts."""
    bag = tmp_path / "missing" / "dir" / "bag"
    line = _one_line(run_cli("launch", "--scenario", "step", "--record", str(bag)))
    assert "does not exist" in line and str(bag.parent) in line
    (tmp_path / "there").mkdir()
    line = _one_line(run_cli("launch", "--scenario", "step", "--record",
                             str(tmp_path / "there")))
    assert "already exists" in line


def test_graph_parameter_typo_is_refused(tmp_path: Path) -> None:
    """``controller: {w00: 45}`` in a graph file names node, parameter and the known ones."""
    g = tmp_path / "typo.yaml"
    g.write_text("nodes:\n  plant: {executable: twomass-plant}\n  controller:\n"
                 "    executable: twomass-controller\n    parameters: {w00: 45}\n")
    line = _one_line(run_cli("launch", "--graph", str(g), "--scenario", "step"))
    assert "'controller'" in line and "'w00'" in line and "w0, xi" in line


def test_evaluate_unknown_preset_and_model_name(tmp_path: Path) -> None:
    """--preset nosuch and --model nosuch=FILE: exit 2 naming them and the known ones."""
    bag = Path(__file__).resolve().parents[2] / "bags" / "step_kalman.bag"
    out = tmp_path / "ev"
    line = _one_line(run_cli("evaluate", "--bag", str(bag), "--out", str(out),
                             "--preset", "nosuch"))
    assert "'nosuch'" in line and "rig" in line and "clean" in line
    line = _one_line(run_cli("evaluate", "--bag", str(bag), "--out", str(out),
                             "--model", "nosuch=m.json"))
    assert "'nosuch'" in line and "kalman" in line and "nn_ff" in line
    line = _one_line(run_cli("evaluate", "--bag", str(bag), "--out", str(out),
                             "--estimators", "kalman", "--model", "nn_ff=m.json"))
    assert "'nn_ff'" in line and "kalman" in line
    assert not (out / "metrics.json").exists()


@pytest.mark.parametrize("args", [
    ("topic", "echo", "bad topic!!"),
    ("topic", "hz", "/a//b"),
    ("param", "get", "bad node!!", "w0"),
    ("param", "set", "/controller", "a..b", "1"),
    ("param", "list", "/1controller"),
])
def test_invalid_ros_names_are_one_line(args: tuple[str, ...]) -> None:
    """An invalid node, topic or parameter name is refused before any discovery."""
    line = _one_line(run_cli(*args, "--timeout", "1"))
    assert "not a valid" in line or "not valid" in line


@pytest.mark.parametrize(("args", "words"), [
    (("topic", "hz", "/x", "--duration", "nan"), "--duration nan"),
    (("topic", "echo", "/x", "--count", "0"), "--count 0"),
    (("param", "list", "/controller", "--timeout", "-1"), "--timeout -1"),
])
def test_tool_numbers_are_checked(args: tuple[str, ...], words: str) -> None:
    """NaN or negative times and counts are refused before any discovery."""
    assert words in _one_line(run_cli(*args))
