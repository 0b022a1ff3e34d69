"""The estimator process that ``twomass estimator start`` spawns ahead of its arguments."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from twomass_common.errors import ConfigError
from twomass_nodes import locks, prestart


def test_a_spawned_estimator_without_arguments_ends_quietly(tmp_path: Path) -> None:
    """Closing its stdin before its run is known (no run, a refusal) ends it, code 0,
    having imported its code and started no node."""
    log = tmp_path / "log"
    proc = prestart.spawn_estimator("kalman", log)
    time.sleep(0.2)
    assert proc.poll() is None  # importing, then waiting for its arguments
    prestart.hand_arguments(proc, None)
    assert proc.wait(30) == 0
    assert log.read_text() == ""


def test_node_arguments_carry_the_run() -> None:
    """Mode, preset and period come from the run's info; the node is named after it."""
    argv = prestart.node_arguments("kalman", {"mode": "realtime", "preset": "clean",
                                            "plant": {"Ts": 0.002}},
                                 model=None, params=[("q_mL", "1e-3")])
    assert argv[:3] == ["--ros-args", "-r", "__node:=estimator_kalman"]
    pairs = [argv[i + 1] for i, a in enumerate(argv) if a == "-p"]
    assert pairs == ["estimator:=kalman", "preset:=clean", "mode:=realtime",
                     "use_sim_time:=false", "follow_run:=true", "Ts:=0.002",
                     "q_mL:=1e-3"]


def test_a_start_left_before_its_run_ends_its_process_and_frees_the_name(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """``Starting`` left unhanded (the session found no run): the process ends, the log
    goes, and the name can be started again at once."""
    monkeypatch.setenv("ROS_DOMAIN_ID", "231")
    with prestart.Starting("luenberger", None) as starting:
        proc, log = starting.proc, starting.log
        with pytest.raises(ConfigError, match="runs already"):
            prestart.Starting("luenberger", None)
    assert proc.returncode == 0
    assert not log.exists()
    fd = locks.estimator_lock("231", "luenberger")
    if fd is not None:
        os.close(fd)


def test_an_unknown_estimator_is_refused_before_any_process() -> None:
    """One line naming the known ones."""
    with pytest.raises(ConfigError, match="unknown estimator 'nosuch'"):
        prestart.Starting("nosuch", None)
