"""``twomass bag replay``: estimator nodes on a recorded run give what the simulator gave."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.conftest import run_cli
from twomass_bags.bagio import read_run
from twomass_common import topics


def test_replay_matches_in_loop_estimates(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """Replaying a simulated run into a Kalman node reproduces its in-loop estimates exactly."""
    sim, out = tmp_path / "sim.bag", tmp_path / "replayed.bag"
    run_cli("simulate", "--scenario", "step", "--plant", "clean", "--estimators", "kalman",
            "--out", str(sim), check=True, env=ros_env)
    proc = run_cli("bag", "replay", str(sim), "--estimators", "kalman", "--out", str(out),
                   check=True, env=ros_env)
    assert "/twomass/estimate/kalman: 1000" in proc.stdout
    a, b = read_run(sim), read_run(out)
    est = topics.estimate_topic("kalman")
    np.testing.assert_array_equal(b.topic(est).t_ns, a.topic(est).t_ns)
    np.testing.assert_array_equal(b.topic(est).values, a.topic(est).values)
    np.testing.assert_array_equal(b.topic(topics.MEASUREMENT).values,
                                  a.topic(topics.MEASUREMENT).values)


def test_replay_unknown_estimator_is_one_line(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """An estimator name that does not exist ends the replay with one line and exit code 2."""
    sim = tmp_path / "sim.bag"
    run_cli("simulate", "--scenario", "step", "--plant", "clean", "--out", str(sim),
            check=True, env=ros_env)
    proc = run_cli("bag", "replay", str(sim), "--estimators", "nosuch", "--out",
                   str(tmp_path / "o.bag"), env=ros_env)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("twomass: error: ")
    assert "nosuch" in proc.stderr
    assert not (tmp_path / "o.bag").exists()
