"""One run per domain: a second graph, or a second controller, is refused, never mixed in."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy as np

from tests.conftest import BIN, run_cli
from twomass_bags.bagio import read_run
from twomass_common import topics
from twomass_nodes.locks import domain_held

SCENARIO = """\
name: short
duration: {duration}
w_ref: {{interp: step, points: [[0.0, 0.0], [0.02, 0.3]]}}
"""


def _scenario(tmp_path: Path, duration: float) -> Path:
    p = tmp_path / f"s{duration:g}.yaml"
    p.write_text(SCENARIO.format(duration=duration))
    return p


def test_second_launch_on_a_busy_domain_is_refused_and_the_first_run_is_intact(
        ros_env: dict[str, str], tmp_path: Path) -> None:
    """Launch B once A holds its domain (A's first moment: its lock, before any node is
    up) on A's domain: B names the domain and exits 2 without starting a node; A
    completes, one state message per sample in its bag."""
    bag_a, bag_b = tmp_path / "a.bag", tmp_path / "b.bag"
    a = subprocess.Popen(
        [str(BIN / "twomass"), "launch", "--scenario", str(_scenario(tmp_path, 2.0)),
         "--plant", "ideal", "--feedback", "none", "--rate", "1", "--record", str(bag_a)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ros_env)
    try:
        # A's interpreter and imports take 0.3 s idle and seconds on a busy machine.
        end = time.monotonic() + 60
        while not domain_held(ros_env["ROS_DOMAIN_ID"]) and a.poll() is None \
                and time.monotonic() < end:
            time.sleep(0.02)
        b = run_cli("launch", "--scenario", str(_scenario(tmp_path, 1.0)), "--record",
                    str(bag_b), env=ros_env, timeout=120)
        out_a, err_a = a.communicate(timeout=120)
    finally:
        if a.poll() is None:
            a.kill()
    assert b.returncode == 2, b.stdout + b.stderr
    err = b.stderr.strip().splitlines()
    assert len(err) == 1 and f"ROS_DOMAIN_ID={ros_env['ROS_DOMAIN_ID']}" in err[0], err
    assert "started" not in b.stdout
    assert not bag_b.exists()
    assert a.returncode == 0, out_a + err_a
    run = read_run(bag_a)
    stamps = run.topic(topics.STATE).t_ns
    assert stamps.size == 2000 and np.unique(stamps).size == stamps.size


def test_graph_with_two_controllers_is_refused(ros_env: dict[str, str],
                                               tmp_path: Path) -> None:
    """A graph file with a second node in the controller role: exit 2, nothing started."""
    g = tmp_path / "two.yaml"
    g.write_text("name: two\nnodes:\n  plant: {executable: twomass-plant}\n"
                 "  reference: {executable: twomass-reference}\n"
                 "  controller: {executable: twomass-controller}\n"
                 "  controller2: {executable: twomass-controller, role: controller}\n")
    res = run_cli("launch", "--graph", str(g), "--scenario", "step", env=ros_env,
                  timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "two controller nodes" in res.stderr
    assert "started" not in res.stdout


def test_a_controller_from_elsewhere_ends_the_run_with_the_reason(
        ros_env: dict[str, str], tmp_path: Path) -> None:
    """A stray controller process joins a running graph: the plant sees two publishers of
    the command, ends the run, and the launcher fails naming the plant."""
    launch = subprocess.Popen(
        [str(BIN / "twomass"), "launch", "--scenario", str(_scenario(tmp_path, 30.0)),
         "--plant", "clean", "--rate", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ros_env)
    stray = None
    try:
        assert launch.stdout is not None
        for line in launch.stdout:
            if "connected" in line:
                break
        stray = subprocess.Popen(
            [str(BIN / "twomass-controller"), "--ros-args", "-r", "__node:=stray"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ros_env)
        out, err = launch.communicate(timeout=60)
    finally:
        for p in (launch, stray):
            if p is not None and p.poll() is None:
                p.kill()
    assert launch.returncode != 0
    assert "/twomass/command" in out + err and "one run per domain" in out + err
