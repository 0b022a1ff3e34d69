"""Node executables refuse bad start-up arguments in one line, before they run."""

from __future__ import annotations

import re
import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import BIN, run_cli
from twomass_bringup.graph import declared_parameters


def _node(exe: str, *ros_args: str, env: dict[str, str], cwd: Path | None = None,
          timeout: float = 60) -> subprocess.CompletedProcess[str]:
    """Run a node executable with ``--ros-args ROS_ARGS`` until it exits."""
    return subprocess.run([str(BIN / exe), "--ros-args", *ros_args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=timeout, check=False)


def _refused(proc: subprocess.CompletedProcess[str]) -> str:
    """The single stderr line of a node that refused to start (exit code 2)."""
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and ": error: " in lines[0], proc.stderr
    return lines[0]


EXTRA = {"twomass-estimator": ("-p", "estimator:=kalman"),
         "twomass-recorder": ("-p", "output:=never.bag")}


@pytest.mark.parametrize("exe", ["twomass-plant", "twomass-reference", "twomass-controller",
                                 "twomass-estimator", "twomass-recorder"])
def test_undeclared_override_is_refused(exe: str, ros_env: dict[str, str],
                                        tmp_path: Path) -> None:
    """``-p w00:=45`` is refused naming the parameter; the known names are what the graph
    check (twomass_bringup.graph.declared_parameters) accepts for this executable."""
    proc = _node(exe, *EXTRA.get(exe, ()), "-p", "w00:=45", env=ros_env, cwd=tmp_path)
    line = _refused(proc)
    assert "'w00'" in line
    m = re.search(r"expected one of: (.*)\)$", line)
    assert m is not None, line
    known = set(m.group(1).split(", "))
    want = declared_parameters(exe, estimator="kalman" if exe == "twomass-estimator" else "")
    assert want is not None and known == set(want)
    assert not (tmp_path / "never.bag").exists()


@pytest.mark.parametrize("rule", [("-r", "foo"), ("-r", "__node:=bad-name"), ("-p", "x"),
                                  ("--no-such-flag",)])
def test_malformed_ros_args_are_one_line(rule: tuple[str, ...],
                                         ros_env: dict[str, str]) -> None:
    """A malformed remap or override rule: one line, exit 2, not rcl's traceback."""
    line = _refused(_node("twomass-reference", *rule, env=ros_env))
    assert "ROS arguments" in line


def test_hosted_node_refuses_bad_arguments(ros_env: dict[str, str]) -> None:
    """twomass-nodes: node-local arguments are checked the same way."""
    for args, words in ((("-r", "foo"), "remap rule"), (("-p", "w00:=45"), "'w00'")):
        proc = subprocess.run([str(BIN / "twomass-nodes"), "--node", "twomass-reference",
                               "--ros-args", *args], capture_output=True, text=True,
                              env=ros_env, timeout=60, check=False)
        assert words in _refused(proc)


def test_float_parameter_of_wrong_type_is_refused(ros_env: dict[str, str],
                                                  tmp_path: Path) -> None:
    """A string for a float parameter (declared with dynamic typing) is refused."""
    line = _refused(_node("twomass-reference", "-p", "Ts:=abc", env=ros_env))
    assert "'reference.Ts' = 'abc'" in line
    line = _refused(_node("twomass-recorder", "-p", "output:=never.bag", "-p",
                          "flush_period:=abc", env=ros_env, cwd=tmp_path))
    assert "flush_period" in line
    assert not (tmp_path / "never.bag").exists()


def test_bag_record_bad_topic_is_refused(ros_env: dict[str, str], tmp_path: Path) -> None:
    """``bag record 'bad topic!!'`` is refused at once instead of recording nothing forever."""
    out = tmp_path / "b"
    proc = run_cli("bag", "record", "bad topic!!", "-o", str(out), env=ros_env, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("twomass: error: topic ")
    assert not out.exists()


@pytest.fixture
def reference(ros_env: dict[str, str]) -> Iterator[str]:
    """A running reference node named /ref_params, until the test ends."""
    p = subprocess.Popen([str(BIN / "twomass-reference"), "--ros-args", "-r",
                          "__node:=ref_params"], env=ros_env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        yield "/ref_params"
    finally:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def test_param_get_set_unknown_name(reference: str, ros_env: dict[str, str]) -> None:
    """param get/set of an undeclared name: one line naming node and parameter."""
    ok = run_cli("param", "get", reference, "Ts", "--timeout", "20", env=ros_env)
    assert ok.returncode == 0 and ok.stdout.strip() == "0.001", ok.stderr
    for cmd in (("get", reference, "nosuch"), ("set", reference, "nosuch", "3")):
        proc = run_cli("param", *cmd, "--timeout", "20", env=ros_env)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "'/ref_params'" in lines[0] and "'nosuch'" in lines[0]
        assert "Ts" in lines[0]
