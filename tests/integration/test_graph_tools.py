"""Topic and parameter tools on a running graph; the controller's feedback swapped live."""

from __future__ import annotations

import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import BIN, run_cli
from twomass_bags.bagio import read_run
from twomass_common import topics


def _estimator() -> str:
    """An estimator that needs no trained model file."""
    from twomass_estimators import registry

    have = registry.available()
    for name in ("luenberger", "kalman"):
        if name in have:
            return name
    pytest.skip("no model-free estimator registered")


@pytest.fixture
def graph(ros_env: dict[str, str], tmp_path: Path) -> Iterator[tuple[subprocess.Popen[str],
                                                                      Path, str]]:
    """A graph paced at real time that stays up until SIGINT, with one estimator."""
    est = _estimator()
    bag = tmp_path / "live.bag"
    proc = subprocess.Popen(
        [str(BIN / "twomass"), "launch", "--scenario", "step", "--plant", "clean",
         "--estimators", est, "--rate", "1", "--keep-running", "--record", str(bag)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ros_env)
    assert proc.stdout is not None
    for line in proc.stdout:
        if "connected" in line:
            break
    else:
        pytest.fail(f"graph did not come up: {proc.stderr.read() if proc.stderr else ''}")
    try:
        yield proc, bag, est
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_tools_and_live_feedback_swap(graph: tuple[subprocess.Popen[str], Path, str],
                                      ros_env: dict[str, str]) -> None:
    """node/topic/param tools answer; a bad value is refused with its reason; swapping the
    feedback to the estimator takes effect at one sample with no sample lost."""
    proc, bag, est = graph
    nodes = run_cli("node", "list", "--wait", "3", env=ros_env, check=True).stdout.split()
    assert {"/plant", "/reference", "/controller", f"/estimator_{est}", "/recorder"} <= set(nodes)
    listed = run_cli("topic", "list", "--wait", "3", env=ros_env, check=True).stdout.split()
    assert {topics.MEASUREMENT, topics.COMMAND, topics.estimate_topic(est)} <= set(listed)
    hz = run_cli("topic", "hz", topics.MEASUREMENT, "--duration", "1", env=ros_env,
                 check=True).stdout
    assert "average rate" in hz and "Hz" in hz

    assert run_cli("param", "get", "/controller", "w0", env=ros_env,
                   check=True).stdout.strip() == "40.0"
    bad = run_cli("param", "set", "/controller", "w0", "-1", env=ros_env)
    assert bad.returncode == 2 and "w0" in bad.stderr and "out of range" in bad.stderr
    none = run_cli("param", "set", "/controller", "feedback", "nosuch", env=ros_env)
    assert none.returncode == 2 and "no node publishes /twomass/estimate/nosuch" in none.stderr
    run_cli("param", "set", "/controller", "feedback", est, env=ros_env, check=True)
    assert run_cli("param", "get", "/controller", "feedback", env=ros_env,
                   check=True).stdout.strip() == est
    # Wait until commands fed back from the estimator are on the wire.
    echo = run_cli("topic", "echo", topics.COMMAND, "--count", "3000", env=ros_env,
                   check=True).stdout
    assert f"frame_id: {est}" in echo and "name: [me_ref, w2_fb, ms_fb]" in echo

    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    run = read_run(bag)
    cmd = run.topic(topics.COMMAND)
    n = len(cmd)
    assert cmd.t_ns.tolist() == list(range(0, n * 1_000_000, 1_000_000))
    frames = np.array(cmd.frame_ids)
    swap = int(np.argmax(frames == est))
    assert 0 < swap and set(frames[:swap]) == {"true"} and set(frames[swap:]) == {est}
    # From the swap on, the fed-back values are the estimator's, sample for sample.
    e = run.topic(topics.estimate_topic(est))
    idx = np.searchsorted(e.t_ns, cmd.t_ns[swap:])
    np.testing.assert_array_equal(cmd["w2_fb"][swap:], e["w2"][idx])
