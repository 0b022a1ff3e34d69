"""The launcher when things go wrong, and graphs that must not see each other."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

from tests.conftest import BIN, next_domain_id, run_cli
from twomass_bags.bagio import read_run
from twomass_common import topics
from twomass_testing.processes import GraphProcess, process_alive, wait_ended

SHORT = """\
name: short
duration: {duration}
w_ref: {{interp: step, points: [[0.0, 0.0], [0.02, 0.3]]}}
"""


def _scenario(tmp_path: Path, duration: float) -> Path:
    p = tmp_path / f"s{duration:g}.yaml"
    p.write_text(SHORT.format(duration=duration))
    return p




def test_killed_node_is_named_the_rest_stopped_the_bag_readable(
        ros_env: dict[str, str], tmp_path: Path) -> None:
    """SIGKILL of the controller mid-run: the launcher names it, exits non-zero, stops every
    other node, and the bag recorded so far opens."""
    bag = tmp_path / "killed.bag"
    proc = subprocess.Popen(
        [str(BIN / "twomass"), "launch", "--scenario", str(_scenario(tmp_path, 20.0)),
         "--plant", "clean", "--rate", "1", "--record", str(bag)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ros_env)
    pids: dict[str, int] = {}
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            m = re.search(r"started (\S+) \(.*pid (\d+)\)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            if "connected" in line:
                break
        time.sleep(1.5)  # part of the run, not a timing assertion
        os.kill(pids["/controller"], signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, err
    assert "node /controller died (killed by SIGKILL)" in err
    assert not [n for n, pid in pids.items() if process_alive(pid)]
    run = read_run(bag)
    n = run.counts[topics.STATE]
    assert 0 < n < 20000
    # What was recorded is the run up to the kill, without gaps; the killed controller's
    # last commands may be lost with it (SIGKILL leaves no time to deliver them).
    for t in (topics.STATE, topics.COMMAND):
        stamps = run.topic(t).t_ns.tolist()
        assert stamps == list(range(0, len(stamps) * 1_000_000, 1_000_000)), t
    assert n - 50 < run.counts[topics.COMMAND] <= n


def test_nodes_end_when_their_launcher_alone_is_killed(launch_graph: Any) -> None:
    """SIGKILL of the launcher's process only (``kill -9 PID``, not its group): the fork
    server it started exits with it, and every node, forked from that server, gets its
    parent-death signal and ends; nothing of the graph is left."""
    g: GraphProcess = launch_graph("--scenario", "step", "--plant", "clean", "--mode",
                                   "realtime", "--keep-running")
    pids = g.node_pids()
    assert len(pids) >= 3, g.output
    os.kill(g.pid, signal.SIGKILL)
    g.proc.wait()
    left = wait_ended(pids, 20.0)
    assert not left, f"node processes {left} outlived their killed launcher"
    group = [p for p in map(int, filter(str.isdigit, os.listdir("/proc")))
             if _pgid(p) == g.pid]
    assert wait_ended(group, 10.0) == [], "the launcher's helpers outlived it"


def _pgid(pid: int) -> int:
    try:
        return os.getpgid(pid)
    except OSError:
        return -1


def test_two_graphs_on_two_domains_do_not_see_each_other(tmp_path: Path) -> None:
    """Two launches at once on different ROS_DOMAIN_IDs: each bag holds its own run only."""
    scen = str(_scenario(tmp_path, 0.2))
    procs = []
    for i in (1, 2):
        env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
               "ROS_DOMAIN_ID": str(next_domain_id())}
        procs.append(subprocess.Popen(
            [str(BIN / "twomass"), "launch", "--scenario", scen, "--plant", "rig", "--set",
             f"plant.seed={i}", "--record", str(tmp_path / f"g{i}.bag")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env))
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    runs = [read_run(tmp_path / f"g{i}.bag") for i in (1, 2)]
    for i, run in enumerate(runs, start=1):
        assert run.info["seed"] == i
        for t in (topics.REFERENCE, topics.MEASUREMENT, topics.STATE, topics.COMMAND):
            assert run.topic(t).t_ns.tolist() == list(range(0, 200_000_000, 1_000_000)), t
    # Different noise seeds: had the graphs mixed, the torque measurements would agree.
    me1 = runs[0].topic(topics.MEASUREMENT)["me"]
    me2 = runs[1].topic(topics.MEASUREMENT)["me"]
    assert (me1 != me2).mean() > 0.9


def test_bad_input_is_one_line_and_exit_2(ros_env: dict[str, str], tmp_path: Path) -> None:
    """An unknown estimator, a missing graph file, a negative rate or an impossible domain id
    is refused before anything starts."""
    for args, words in (
            (["--estimators", "nosuch"], "unknown estimator 'nosuch'"),
            (["--graph", str(tmp_path / "missing.yaml")], "graph file"),
            (["--rate", "-1"], "--rate -1.0: expected a finite number >= 0")):
        res = run_cli("launch", "--scenario", "step", *args, env=ros_env, timeout=60)
        assert res.returncode == 2, res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("twomass: error:") and words in lines[0]
    res = run_cli("launch", "--scenario", "step", env={**ros_env, "ROS_DOMAIN_ID": "240"})
    assert res.returncode == 2 and "ROS_DOMAIN_ID='240'" in res.stderr
