"""Node processes forked from the fork server: what is forked, and that a forked node is
a process of its own as an exec'd one is (session, name, environment, log, exit codes)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from twomass_bringup import forking

BIN = Path(sys.executable).parent


def test_only_the_projects_node_scripts_beside_this_interpreter_are_forked(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Our node scripts fork; the CLI, a script of the same name elsewhere and any
    other program start with exec, and so does everything with TWOMASS_EXEC_NODES=1."""
    assert forking.forkable([str(BIN / "twomass-plant"), "--ros-args"]) == \
        "twomass_nodes.plant:main"
    assert forking.forkable([str(BIN / "twomass-nodes")]) == "twomass_nodes.host:main"
    assert forking.forkable([str(BIN / "twomass")]) is None
    assert forking.forkable([str(tmp_path / "twomass-plant")]) is None
    assert forking.forkable(["/bin/sleep", "1"]) is None
    assert forking.forkable([]) is None
    monkeypatch.setenv(forking.ENV_EXEC, "1")
    assert forking.forkable([str(BIN / "twomass-plant")]) is None
    assert forking.warm(["twomass-plant"]) is False


def _wait_for(done: object, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if done():  # type: ignore[operator]
            return True
        time.sleep(0.05)
    return False


def test_a_forked_node_is_its_own_process_and_ends_as_one(tmp_path: Path) -> None:
    """Own session, its script's name, the environment it was given, its output in its
    log; SIGINT ends it with exit code 0 and SIGKILL reads as a negative code."""
    assert forking.warm(["twomass-reference"])
    argv = [str(BIN / "twomass-reference"), "--ros-args", "-r", "__node:=forked_ref"]
    log = tmp_path / "reference.log"
    # The environment it is given, not the server's: rcl writes its log files where
    # ROS_LOG_DIR says.
    env = {**os.environ, "ROS_LOG_DIR": str(tmp_path / "roslog")}
    node = forking.start("twomass_nodes.reference:main", argv, log, env)
    try:
        assert node.poll() is None
        # (The child sets itself up after the fork: wait for it.)
        assert _wait_for(lambda: any((tmp_path / "roslog").glob("*")), 15), log.read_text()
        assert os.getsid(node.pid) == node.pid
        assert Path(f"/proc/{node.pid}/comm").read_text().strip() == "twomass-referen"
        assert Path(f"/proc/{node.pid}/cmdline").read_bytes().replace(b"\0", b" ").strip() \
            == " ".join(argv).encode()
        with pytest.raises(subprocess.TimeoutExpired):
            node.wait(timeout=0.1)
        time.sleep(1.0)  # up and spinning
        node.send_signal(signal.SIGINT)
        assert node.wait(timeout=15) == 0
        assert node.returncode == 0
    finally:
        node.kill()
    assert log.exists()

    killed = forking.start("twomass_nodes.reference:main", argv, tmp_path / "k.log", env)
    killed.kill()
    assert killed.wait(timeout=15) == -signal.SIGKILL


def test_a_forked_node_refusing_its_arguments_exits_2_with_one_line_in_its_log(
        tmp_path: Path) -> None:
    """The refusal an exec'd node prints, in the log the launcher quotes."""
    assert forking.warm(["twomass-controller"])
    log = tmp_path / "controller.log"
    node = forking.start("twomass_nodes.controller:main",
                         [str(BIN / "twomass-controller"), "--ros-args", "-r", "bad name:=x"],
                         log, dict(os.environ))
    assert node.wait(timeout=30) == 2
    lines = [ln for ln in log.read_text().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("twomass-controller: error: "), lines


def test_the_value_a_node_script_returns_is_its_exit_code(tmp_path: Path) -> None:
    """As its console script would: ``sys.exit(main())`` (the recorder returns its code)."""
    assert forking.warm(["twomass-recorder"])
    log = tmp_path / "recorder.log"
    node = forking.start("twomass_nodes.recorder:main", [str(BIN / "twomass-recorder")],
                         log, dict(os.environ))
    assert node.wait(timeout=30) == 2, log.read_text()
    assert "parameter 'output' is empty" in log.read_text()
