"""With the example installed (a temporary --target), ``twomass`` runs it by name."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from twomass_reduced_observer.register import reduced_observer

from twomass_bags.bagio import read_run, sample_table
from twomass_estimators.base import run_open_loop

BIN = Path(sys.executable).parent


def twomass(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    """Run ``twomass ARGS...``; a failure shows its output."""
    proc = subprocess.run([str(BIN / "twomass"), *args], capture_output=True, text=True,
                          env=env, timeout=300, check=False)
    assert proc.returncode == 0, f"twomass {' '.join(args)}:\n{proc.stdout}\n{proc.stderr}"
    return proc


def test_simulate_records_the_plugins_estimate(installed: dict[str, str],
                                               tmp_path: Path) -> None:
    """``--estimators reduced_observer``: its topic is in the bag and equals offline replay."""
    bag = tmp_path / "run"
    twomass("simulate", "--scenario", "step", "--plant", "rig", "--estimators",
            "reduced_observer", "--out", str(bag), env=installed)
    run = read_run(bag)
    assert run.estimators == ["reduced_observer"]
    cols = sample_table(run)
    w2_hat, ms_hat = run_open_loop(reduced_observer(preset="rig"), cols["w1_meas"],
                                   cols["me_meas"])
    assert np.array_equal(cols["reduced_observer.w2"], w2_hat)
    assert np.array_equal(cols["reduced_observer.ms"], ms_hat)


def test_feedback_keeps_the_closed_loop_stable(installed: dict[str, str],
                                               tmp_path: Path) -> None:
    """``--feedback reduced_observer`` on ``closed_loop`` (rig): w2 settles on w_ref, ms calm."""
    bag = tmp_path / "fb"
    twomass("simulate", "--scenario", "closed_loop", "--plant", "rig", "--feedback",
            "reduced_observer", "--out", str(bag), env=installed)
    cols = sample_table(read_run(bag))
    t = cols["t"]
    assert t.size == 4000 and set(cols["feedback"]) == {"reduced_observer"}
    assert np.all(np.isfinite(cols["w2"])) and np.all(np.isfinite(cols["ms"]))
    # The last 0.5 s hold w_ref = -0.5 with no load: a stable loop has settled there.
    tail = t >= 3.5
    assert np.max(np.abs(cols["w2"][tail] - cols["w_ref"][tail])) < 0.01
    assert np.std(cols["ms"][tail]) < 0.01
    assert np.max(np.abs(cols["ms"])) < 1.0


def test_swapped_in_on_a_running_graph(installed: dict[str, str], launch_graph: Any,
                                       ros_client: Any, monkeypatch: pytest.MonkeyPatch,
                                       ) -> None:
    """With the plug-in installed, ``twomass estimator start`` brings it into a running
    graph and the controller takes it as its feedback through SetParameters, at a sample
    boundary (the twomass_testing fixtures start the graph and watch the streams)."""
    from twomass_common import topics

    monkeypatch.setenv("PYTHONPATH", installed["PYTHONPATH"])
    launch_graph("--scenario", "closed_loop", "--plant", "rig", "--rate", "1",
                 "--keep-running")
    env = dict(os.environ)
    start = subprocess.run([str(BIN / "twomass"), "estimator", "start", "reduced_observer"],
                           env=env, capture_output=True, text=True, timeout=120)
    assert start.returncode == 0, start.stderr
    cmd = ros_client.record(topics.COMMAND, topics.COMMAND_NAMES)
    # As `twomass use` does: the controller may not have discovered a node started a
    # moment ago, and refuses it until then.
    for _ in range(20):
        res = ros_client.set_parameters("/controller", {"feedback": "reduced_observer"})
        if res == [(True, "")] or "no node publishes" not in res[0][1]:
            break
        ros_client.spin(0.2)
    assert res == [(True, "")]
    ros_client.wait_for(cmd, lambda s: len(s) > 0 and s.frame_ids[-1] == "reduced_observer",
                        30.0, "commands fed by reduced_observer")
    frames = cmd.frame_ids
    i = frames.index("reduced_observer")
    assert set(frames[:i]) <= {"true"} and set(frames[i:]) == {"reduced_observer"}
    # Nothing missing or doubled across the switch. (Further off, this test's own live
    # subscriber may lose samples: starved for over a second on a loaded machine, the
    # controller's history of 1000 passed it by. The recorder's bags are what is
    # checked for completeness, tests/integration/test_feedback_swap.py.)
    around = np.diff(cmd.t_ns[max(i - 100, 0):i + 100])
    assert (around == 1_000_000).all(), around
    assert (np.diff(cmd.t_ns) > 0).all()
