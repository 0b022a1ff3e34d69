"""Missed samples in real time: the plant stopped (SIGSTOP) for 30 ms, ten times in a run.

The plant integrates the periods it missed and stamps its next measurement after the
gap, as a rig whose real-time loop overran. Fed back, the estimator steps through the
gap (docs/estimator-plugins.md) and the torque command stays what true feedback commands.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from twomass_bags.bagio import RunData, read_run
from twomass_common import topics
from twomass_testing import GraphProcess, RosClient

# Stop times [s of sample time] away from closed_loop's load steps (1 s, 3 s) and its
# reversal (2.0-2.5 s), where the estimators' gap-free error already nears the bound.
STOPS = (0.3, 0.5, 0.7, 1.3, 1.5, 1.7, 2.6, 2.8, 3.4, 3.6)
STOP = 0.030  # s
SETTLED = 0.05  # p.u., from 20 ms after a gap ends
BOUND = 0.2  # p.u., any valid estimate
TS_NS = 1_000_000


def _run(launch_graph: Any, ros_client: RosClient, bag: Path, feedback: str,
         estimators: str) -> RunData:
    g: GraphProcess = launch_graph("--scenario", "closed_loop", "--plant", "rig",
                                   "--feedback", feedback, "--estimators", estimators,
                                   "--mode", "realtime", "--record", str(bag))
    meas = ros_client.record(topics.MEASUREMENT, topics.MEASUREMENT_NAMES)
    g.wait_connected()
    plant = g.pid_of("/plant")
    for t in STOPS:
        ros_client.wait_for(meas, lambda s, t=t: len(s) > 0 and s.t_ns[-1] >= t * 1e9, 60.0,
                            f"the run at t = {t} s")
        os.kill(plant, signal.SIGSTOP)
        time.sleep(STOP)
        os.kill(plant, signal.SIGCONT)
    assert g.wait(timeout=120) == 0, g.output
    return read_run(bag)


def _gap_ends(run: RunData) -> np.ndarray:
    """Stamps [ns] of the measurements that follow a gap of 10 periods or more."""
    t = run.topic(topics.MEASUREMENT).t_ns
    after = np.flatnonzero(np.diff(t) >= 10 * TS_NS) + 1
    return t[after]


def _check(run: RunData, name: str) -> None:
    state = run.topic(topics.STATE)
    est = run.topic(topics.estimate_topic(name))
    at = np.searchsorted(state.t_ns, est.t_ns)
    assert (state.t_ns[at] == est.t_ns).all()  # every estimate has its true sample
    err = np.maximum(np.abs(est["w2"] - state["w2"][at]), np.abs(est["ms"] - state["ms"][at]))
    valid = np.array([topics.split_estimate_frame(f)[1] for f in est.frame_ids])
    assert err[valid].max() < BOUND, (name, float(err[valid].max()))
    ends = _gap_ends(run)
    assert len(ends) >= len(STOPS), ends  # the stops did make gaps
    for end in ends:
        late = valid & (est.t_ns >= end + 20 * TS_NS) & (est.t_ns < end + 150 * TS_NS)
        if late.any():  # a gap right at the end of the run has nothing after it
            assert err[late].max() < SETTLED, (name, end * 1e-9, float(err[late].max()))


def test_fed_back_estimators_survive_a_stopped_plant(launch_graph: Any, ros_client: RosClient,
                                                    tmp_path: Path) -> None:
    """kalman and nn_ff_opt, each fed back through ten 30 ms stops: within the bounds, and
    |me_ref| at most 0.3 p.u. beyond what true feedback commands through the same stops."""
    true = _run(launch_graph, ros_client, tmp_path / "true.bag", "true", "kalman")
    _check(true, "kalman")
    limit = np.abs(true.topic(topics.COMMAND)["me_ref"]).max() + 0.3
    for name in ("kalman", "nn_ff_opt"):
        run = _run(launch_graph, ros_client, tmp_path / f"{name}.bag", name, name)
        _check(run, name)
        me_ref = np.abs(run.topic(topics.COMMAND)["me_ref"]).max()
        assert me_ref <= limit, (name, float(me_ref), float(limit))
