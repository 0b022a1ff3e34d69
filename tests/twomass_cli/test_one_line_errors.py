"""What used to end in an internal error or a banner: one line and exit code 2 now."""

from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

import pytest

from tests.conftest import one_line_error, run_cli

SHIPPED = (Path(__file__).resolve().parents[2] / "src" / "twomass_estimators"
           / "twomass_estimators" / "models" / "rig" / "linear_w2.json")


ROS_COMMANDS = [["topic", "list"], ["node", "list"], ["estimator", "list"], ["use", "kalman"],
                ["param", "set", "/controller", "feedback", "none"], ["bag", "play", "x"],
                ["bag", "record", "-o", "x"], ["view"]]


@pytest.mark.parametrize("cmd", ROS_COMMANDS, ids=lambda c: "_".join(c[:2]))
def test_bad_domain_is_one_line_before_ros_starts(cmd: list[str], tmp_path: Path) -> None:
    """ROS_DOMAIN_ID=abc or 300 with any command that starts rclpy: one line, exit 2."""
    for dom in ("abc", "300"):
        env = {**os.environ, "ROS_DOMAIN_ID": dom}
        proc = run_cli(*cmd, env=env, timeout=60)
        one_line_error(proc, f"ROS_DOMAIN_ID='{dom}'", "0 to 232")
        assert proc.stdout == ""


def test_home_unset_isone_line_error(tmp_path: Path) -> None:
    """No HOME (and no ROS_LOG_DIR): one line naming HOME, not a 12-line rcutils banner."""
    env = {k: v for k, v in os.environ.items() if k not in ("HOME", "ROS_HOME", "ROS_LOG_DIR")}
    for cmd in (["topic", "list"], ["bag", "record", "-o", str(tmp_path / "b")], ["view"]):
        one_line_error(run_cli(*cmd, env=env, timeout=60), "HOME is not set")
    assert not (tmp_path / "b").exists()


def test_ascii_terminal_and_a_non_ascii_path(tmp_path: Path) -> None:
    """PYTHONIOENCODING=ascii and a path with é: the run succeeds, the name is escaped."""
    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    out = tmp_path / "café"
    proc = run_cli("simulate", "--scenario", "step", "--out", str(out), env=env)
    assert proc.returncode == 0, proc.stderr
    assert "caf\\xe9" in proc.stdout and (out / "metadata.yaml").exists()


@pytest.mark.parametrize(("option", "value", "words"), [
    ("--start-offset", "1e308", "start offset"), ("--rate", "1e-308", "rate"),
    ("--wait", "nan", "wait"), ("--rate", "inf", "rate")])
def test_play_bounds(option: str, value: str, words: str) -> None:
    """bag play with an offset, rate or wait that cannot be played: one line."""
    one_line_error(run_cli("bag", "play", "nosuchbag", option, value, timeout=60), words)


def test_models_with_huge_integers(tmp_path: Path) -> None:
    """b2 = 10**400 or a 100000-digit version in a model file: one line, exit 2."""
    doc = json.loads(SHIPPED.read_text())
    for name, patch in (("b2", lambda t: t.replace('"b2": [', '"b2": [1' + "0" * 400 + ", ")),
                        ("version", lambda t: t.replace('"version": 1',
                                                        '"version": ' + "1" * 100_000))):
        f = tmp_path / f"{name}.json"
        f.write_text(patch(json.dumps(doc, indent=1)))
        one_line_error(run_cli("prune", str(f), "--bag", "x", "--out", str(tmp_path / "o.json"),
                          timeout=120), "digits")
    dup = tmp_path / "dup.json"
    dup.write_text(json.dumps(doc, indent=1).replace('"version": 1,',
                                                     '"version": 1,\n "version": 1,'))
    one_line_error(run_cli("prune", str(dup), "--bag", "x", "--out", str(tmp_path / "o.json"),
                      timeout=120), "'version' given twice")


def test_model_from_dev_zero_and_a_fifo(tmp_path: Path) -> None:
    """/dev/zero or a FIFO as a model: refused at once."""
    from twomass_common.errors import ModelFileError
    from twomass_estimators.neural import modelfile

    fifo = tmp_path / "m.json"
    os.mkfifo(fifo)
    for f in ("/dev/zero", fifo):
        with pytest.raises(ModelFileError, match="not a regular file"):
            modelfile.load(f)
    booleans = tmp_path / "bool.json"
    shutil.copy(SHIPPED, booleans)
    doc = json.loads(booleans.read_text())
    doc["weights"]["b2"] = [True]
    booleans.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="must be numbers"):
        modelfile.load(booleans)


def test_noise_whose_sigmas_overflow_is_refused(tmp_path: Path) -> None:
    """plant.me_noise=1.7e308: refused up front, naming the bound; no bag."""
    one_line_error(run_cli("simulate", "--scenario", "step", "--set", "plant.me_noise=1.7e308",
                      "--out", str(tmp_path / "n")), "plant.me_noise", "<= 1000 p.u.")
    assert not (tmp_path / "n").exists()


def test_view_host_is_blamed_not_the_port() -> None:
    """--host 999.1.1.1: the host is named, not the port."""
    line = one_line_error(run_cli("view", "--host", "999.1.1.1", "--port", "18766", timeout=60))
    assert "--host 999.1.1.1" in line and "--port" not in line


def test_repair_never_claims_everything_beside_a_lost_range(capsys: pytest.CaptureFixture[str],
                                                            monkeypatch: pytest.MonkeyPatch,
                                                            tmp_path: Path) -> None:
    """A damaged range the bag's counts do not cover: reported as lost, not 'every message'."""
    from twomass_bags import repair as repair_mod
    from twomass_cli import cmd_bag

    rep = repair_mod.RepairReport(tmp_path / "b", "mcap", counts={"/twomass/state": 14118},
                                  damage=["bytes 10-20: bad chunk (t = 2.352 to 2.702 s)"],
                                  plain=14000, backup=tmp_path / "b.damaged")
    monkeypatch.setattr(repair_mod, "repair", lambda *a, **k: rep)
    cmd_bag._repair(argparse.Namespace(bag=str(tmp_path / "b"), force=True, no_compress=False,
                                       no_backup=False))
    out = capsys.readouterr().out
    assert "every message" not in out and "1 damaged range(s) lost" in out
