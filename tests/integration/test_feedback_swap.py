"""Swapping the fed-back estimator while the rig runs: at a sample boundary, bumpless,
nothing lost; the fallback when the source in use dies; start, stop and reload."""

from __future__ import annotations

import json
import os
import signal
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import BIN, KEEP_PACE, run_cli
from twomass_bags.bagio import read_events, read_run
from twomass_common import topics
from twomass_testing import GraphProcess, RosClient

LONG = """\
name: long_reversal
duration: {duration}
w_ref: {{interp: linear, points: [[0.0, 0.0], [0.3, 0.5], [2.0, 0.5], [2.5, -0.5]]}}
mL: {{interp: step, points: [[0.0, 0.0], [1.0, 0.4]]}}
"""


def _commands(bag: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    run = read_run(bag)
    cmd = run.topic(topics.COMMAND)
    return cmd.t_ns, cmd["me_ref"], list(cmd.frame_ids)


def _changes(frames: list[str]) -> list[tuple[int, str, str]]:
    return [(i, frames[i - 1], frames[i]) for i in range(1, len(frames))
            if frames[i] != frames[i - 1]]


def _events(bag: Path) -> list[dict[str, Any]]:
    """The JSON events recorded on /twomass/events, in order."""
    return read_events(bag)


def _contiguous(t_ns: np.ndarray, Ts_ns: int = 1_000_000) -> bool:
    return bool(t_ns[0] == 0 and (np.diff(t_ns) == Ts_ns).all())


def test_switch_through_set_parameters_is_at_one_boundary_bumpless_and_complete(
        launch_graph: Any, ros_client: RosClient, tmp_path: Path) -> None:
    """none -> kalman at t = 1.6 s of closed_loop (lockstep, rate 1), asked for through the
    SetParameters service by a plain rclpy client: one change of source, at one sample,
    no sample missing or doubled, and the torque-reference step at the switch is no
    larger than the largest sample-to-sample change in the 200 samples before it."""
    bag = tmp_path / "swap.bag"
    g: GraphProcess = launch_graph("--scenario", "closed_loop", "--plant", "rig", "--feedback",
                                   "none", "--estimators", "kalman", "--rate", "1",
                                   "--record", str(bag))
    cmd = ros_client.record(topics.COMMAND, topics.COMMAND_NAMES)
    ros_client.wait_for(cmd, lambda s: len(s) > 0 and s.t_ns[-1] >= 1_600_000_000, 60.0,
                        "the run at t = 1.6 s")
    assert ros_client.set_parameters("/controller", {"feedback": "kalman"}) == [(True, "")]
    assert g.wait(timeout=120) == 0, g.output
    t, me_ref, frames = _commands(bag)
    assert _contiguous(t) and len(t) == 4000
    changes = _changes(frames)
    assert [(a, b) for _, a, b in changes] == [("none", "kalman")], changes
    i = changes[0][0]
    assert t[i] >= 1_600_000_000
    step = abs(me_ref[i] - me_ref[i - 1])
    before = np.abs(np.diff(me_ref[i - 201:i])).max()
    assert step <= before, (step, before)
    ev = _events(bag)
    assert [(e["event"], e["from"], e["to"]) for e in ev] == [("feedback_switch", "none",
                                                               "kalman")]


def test_unknown_or_silent_source_is_refused_with_the_reason(
        launch_graph: Any, ros_client: RosClient) -> None:
    """A source nobody publishes is refused in the parameter result; the loop goes on."""
    launch_graph("--scenario", "step", "--plant", "clean", *KEEP_PACE, "--keep-running")
    res = ros_client.set_parameters("/controller", {"feedback": "nn_nosuch"})
    assert res[0][0] is False and "no node publishes /twomass/estimate/nn_nosuch" in res[0][1]
    res = ros_client.set_parameters("/controller", {"feedback": "bad name!"})
    assert res[0][0] is False and "expected true, none or an estimator name" in res[0][1]
    cmd = ros_client.record(topics.COMMAND, topics.COMMAND_NAMES)
    ros_client.wait_for(cmd, lambda s: len(s) > 50, 30.0, "commands go on")
    assert set(cmd.frame_ids) == {"true"}


def test_killed_source_falls_back_then_restarted_and_switched_back(
        launch_graph: Any, ros_client: RosClient, tmp_path: Path) -> None:
    """SIGKILL of the estimator in use: the run goes on with every sample and one change
    of source to the fallback (with an event); the estimator started again is fed back."""
    scen = tmp_path / "long.yaml"
    scen.write_text(LONG.format(duration=3.0))
    bag = tmp_path / "kill.bag"
    g: GraphProcess = launch_graph("--scenario", str(scen), "--plant", "clean", "--feedback",
                                   "kalman", "--estimators", "kalman", *KEEP_PACE,
                                   "--keep-running", "--record", str(bag))
    cmd = ros_client.record(topics.COMMAND, topics.COMMAND_NAMES)
    ros_client.wait_for(cmd, lambda s: len(s) > 300, 60.0, "the run under way")
    os.kill(g.pid_of("/estimator_kalman"), signal.SIGKILL)
    ros_client.wait_for(cmd, lambda s: "none" in s.frame_ids, 30.0, "the fallback to none")
    g.wait_for_line("the run goes on without it", 10.0)
    env = dict(os.environ)
    assert run_cli("estimator", "start", "kalman", env=env, timeout=120).returncode == 0
    res = run_cli("use", "kalman", env=env, timeout=60)
    assert res.returncode == 0, res.stderr
    ros_client.wait_for(cmd, lambda s: s.frame_ids[-1] == "kalman", 30.0, "kalman again")
    assert g.stop() == 0, g.output
    t, _, frames = _commands(bag)
    assert (np.diff(t) == 1_000_000).all() and t[0] == 0  # nothing missing or doubled
    assert [(a, b) for _, a, b in _changes(frames)] == [("kalman", "none"), ("none", "kalman")]
    kinds = [(e["event"], e["to"]) for e in _events(bag)]
    assert kinds == [("feedback_fallback", "none"), ("feedback_switch", "kalman")]


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_start_reload_stop_on_a_running_graph(mode: str, launch_graph: Any,
                                              ros_client: RosClient, tmp_path: Path) -> None:
    """An estimator started into a running graph publishes and is recorded from its first
    sample; a reload with another parameter file goes through a lifecycle cycle; stop
    removes it; an invalid lifecycle transition is refused without killing the node."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    bag = tmp_path / f"{mode}.bag"
    g: GraphProcess = launch_graph("--scenario", "step", "--plant", "clean", "--mode", mode,
                                   "--keep-running", "--record", str(bag),
                                   *(KEEP_PACE if mode == "lockstep" else ()))
    env = dict(os.environ)
    res = run_cli("estimator", "start", "luenberger", env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "first estimate at t =" in res.stdout
    est = ros_client.record(topics.estimate_topic("luenberger"), topics.ESTIMATE_NAMES)
    ros_client.wait_for(est, lambda s: len(s) > 20, 30.0, "estimates")
    listing = json.loads(run_cli("estimator", "list", "--json", env=env, timeout=60).stdout)
    row = next(r for r in listing if r["name"] == "luenberger")
    assert row["state"] == "active" and row["fed_back"] is False and row["samples"] > 0
    # An invalid transition (activate while active) is refused; the node stays up.
    client = ros_client.node.create_client(ChangeState, "/estimator_luenberger/change_state")
    ros_client.spin_until(client.service_is_ready, 10.0, "change_state")
    fut = client.call_async(ChangeState.Request(
        transition=Transition(id=Transition.TRANSITION_ACTIVATE)))
    ros_client.spin_until(fut.done, 10.0, "answer")
    assert fut.result().success is False
    params = tmp_path / "luen.yaml"
    params.write_text("p1: -150.0\n")
    res = run_cli("estimator", "reload", "luenberger", "--model", str(params), env=env,
                  timeout=120)
    assert res.returncode == 0, res.stderr
    n = len(est)
    ros_client.wait_for(est, lambda s: len(s) > n + 20 and s.frame_ids[-1] == "2", 30.0,
                        "estimates of the reloaded model")
    bad = run_cli("estimator", "reload", "luenberger", "--model", str(tmp_path / "no.yaml"),
                  env=env, timeout=60)
    assert bad.returncode == 2 and "not found" in bad.stderr
    res = run_cli("estimator", "stop", "luenberger", env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    listing = json.loads(run_cli("estimator", "list", "--json", env=env, timeout=60).stdout)
    assert all(r["name"] != "luenberger" for r in listing)
    # Stop returns once the process has ended: a start of the same name right after is
    # not refused as running.
    res = run_cli("estimator", "start", "luenberger", env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert g.stop() == 0, g.output
    run = read_run(bag)
    rec = run.topic(topics.estimate_topic("luenberger"))
    assert len(rec) > 0 and (np.diff(rec.t_ns) > 0).all()


def test_use_of_a_source_that_fails_at_once_is_reported_as_a_fall_back(
        launch_graph: Any, ros_client: RosClient, tmp_path: Path) -> None:
    """A source that is fed back for a few samples and then only marks its estimates not
    valid: the controller falls back within its feedback timeout, and ``twomass use``
    says so (exit 2, both stamps), not that the source is in use."""
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    from twomass_nodes.qos import SAMPLE_QOS

    scen = tmp_path / "long.yaml"
    scen.write_text(LONG.format(duration=30.0))  # the test stops it long before
    launch_graph("--scenario", str(scen), "--plant", "clean", "--mode", "realtime",
                 "--keep-running")
    # Long enough for a test node's lag on a busy machine, short against `use`'s 0.3 s look.
    assert ros_client.set_parameters("/controller", {"feedback_timeout": 0.1}) == [(True, "")]
    node = ros_client.node
    pub = node.create_publisher(JointState, topics.estimate_topic("flaky"), SAMPLE_QOS)
    fed_back: list[bool] = []

    def on_measurement(m: Any) -> None:  # an estimate per sample, at its stamp
        est = JointState()
        est.header.stamp = m.header.stamp
        est.header.frame_id = topics.estimate_frame("flaky", valid=not fed_back)
        est.name = list(topics.ESTIMATE_NAMES)
        est.position = [0.0, 0.0]
        pub.publish(est)

    def on_command(m: Any) -> None:
        if m.header.frame_id == "flaky" and not fed_back:
            fed_back.append(True)

    node.create_subscription(JointState, topics.MEASUREMENT, on_measurement,
                             QoSProfile(depth=1000))
    node.create_subscription(JointState, topics.COMMAND, on_command, QoSProfile(depth=1000))
    ros_client.spin(1.0)  # the controller discovers the publisher
    proc = subprocess.Popen([str(BIN / "twomass"), "use", "flaky"], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    ros_client.spin_until(lambda: proc.poll() is not None, 60.0, "twomass use to end")
    out, err = proc.communicate()
    assert fed_back, ("the controller never fed the source back", out, err)
    assert proc.returncode == 2, (out, err)
    assert "fed flaky back from t = " in err and "but fell back to none at t = " in err, err
