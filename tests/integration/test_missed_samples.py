"""Missed samples in real time: the plant stopped (SIGSTOP) for 30 ms, ten times in a run.

The plant integrates the periods it missed and stamps its next measurement after the
gap, as a rig whose real-time loop overran. Fed back, the estimator steps through the
gap (docs/estimator-plugins.md) and the torque command stays what true feedback commands.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from twomass_bags.bagio import RunData, read_run
from twomass_bringup.scheduling import rt_refusal
from twomass_common import topics
from twomass_sim.runconfig import resolve
from twomass_testing import GraphProcess, RosClient
from twomass_testing.stops import (
    BOUND,
    HELD,
    KEPT,
    SETTLED,
    STOPS,
    held,
    judge,
    kept,
    skipped,
    stop_plant,
)

JUDGED = 2  # stops at least (a busy machine trips the watchdog next to several)
TS_NS = 1_000_000
PRIORITY = 80
# SCHED_FIFO and the automatic CPU plan where permitted: this module runs alone
# (tests/conftest.py), and then the loop keeps its period through the stops.
FIFO = ("--realtime-priority", str(PRIORITY), "--cpus", "auto")
FIFO_REFUSED = rt_refusal(PRIORITY)
# Held to the settled bound in real time: the networks stay under it at most stops, but
# reached 0.052-0.055 p.u. at a stop just after the start transient in some runs
# (docs/estimator-plugins.md, "Gaps in real time, measured"); offline they are held to it.
SETTLED_JUDGED = ("kalman",)


def _run(launch_graph: Any, ros_client: RosClient, bag: Path, feedback: str,
         estimators: str) -> tuple[RunData, list[int]]:
    g: GraphProcess = launch_graph("--scenario", "closed_loop", "--plant", "rig",
                                   "--feedback", feedback, "--estimators", estimators,
                                   "--mode", "realtime", "--record", str(bag),
                                   *(() if FIFO_REFUSED else FIFO))
    seen = stop_plant(g, ros_client)
    assert g.wait(timeout=120) == 0, g.output
    return read_run(bag), seen


def _check(run: RunData, seen: list[int], name: str, *, judge_it: bool = True) -> None:
    """Around each stop, from the sample before it to 150 ms after: every valid estimate
    within BOUND of the true state; with SCHED_FIFO, for SETTLED_JUDGED, within SETTLED
    from 20 ms after the gap as well. (A machine that starves the loop adds gaps of its
    own, anywhere; those are not judged here, and a load step inside one is a change no
    estimator can see.)"""
    gaps, left_out = judge(run, seen, name)
    for end in left_out:
        print(f"{name}: the gap ending at {end:.3f} s is not judged (next to a load step, "
              "the reversal or a watchdog trip)")
    for g in gaps:
        print(f"{name}: gap of {(g.end_ns - g.before_ns) / 1e6:.0f} ms ending at "
              f"{g.end_ns * 1e-9:.3f} s: peak {g.peak:.3f}, from 20 ms after {g.settled:.3f} p.u.")
    if not judge_it:
        return
    assert len(gaps) >= JUDGED, (name, len(gaps))
    worst = max(gaps, key=lambda g: g.peak)
    assert worst.peak < BOUND, (name, worst)
    if not FIFO_REFUSED and name in SETTLED_JUDGED:
        late = max(gaps, key=lambda g: g.settled)
        assert late.settled < SETTLED, (name, late)


def test_the_sample_after_a_stop_measures_its_own_period(launch_graph: Any,
                                                          ros_client: RosClient,
                                                          tmp_path: Path) -> None:
    """After each stop the plant publishes the speed of the period that ends there (a
    count difference over one Ts, as every period's), not the mean over the whole gap."""
    run, _ = _run(launch_graph, ros_client, tmp_path / "true.bag", "true", "kalman")
    meas, state = run.topic(topics.MEASUREMENT), run.topic(topics.STATE)
    at = np.searchsorted(state.t_ns, meas.t_ns)
    after = np.flatnonzero(np.diff(meas.t_ns) >= 10 * TS_NS) + 1
    assert after.size >= len(STOPS) // 2, after.size
    # The mean over a period against the speed at its end: half a period of the motor's
    # acceleration there (eq. 1: T1 dw1/dt = me - ms, taken 1.5 times for its change
    # within the period and the friction), and 0.01 for the encoder's counts (one is
    # about 0.001 p.u. a period at 36000 ppr) and the rest. At the torque limit that is
    # 0.02; a loaded machine can shake the loop into a shaft torque of several p.u., and
    # the acceleration with it. The mean over a 30 ms gap would be off by tenths.
    T1 = resolve(scenario="closed_loop", plant="rig").plant.T1
    k = at[after]
    bound = 0.01 + 1.5 * 0.5 * TS_NS * 1e-9 * np.abs(state["me"][k] - state["ms"][k]) / T1
    err = np.abs(meas["w1"][after] - state["w1"][k])
    worst = int(np.argmax(err - bound))
    assert (err < bound).all(), (meas.t_ns[after[worst]] * 1e-9, float(err[worst]),
                                 float(bound[worst]))


def test_fed_back_estimators_survive_a_stopped_plant(launch_graph: Any, ros_client: RosClient,
                                                    tmp_path: Path) -> None:
    """kalman and nn_ff_opt beside true feedback, then each fed back, through ten 30 ms
    stops. kalman, a model, is held to the bounds in every run (with SCHED_FIFO also to
    the settled one). The network (to the hard bound), and |me_ref| fed back at most
    0.3 p.u. beyond what true feedback commands through the same stops, are asserted
    where both runs kept their period and the plant its commands
    (``twomass_testing.stops.kept``); else their figures are printed: a loop the machine
    or the transport starved (the torque of true feedback too then reaches its limit) is
    no verdict on an estimator, and the networks are judged through gaps offline as well
    (tests/twomass_sim/test_drops.py)."""
    print("SCHED_FIFO refused: " + FIFO_REFUSED if FIFO_REFUSED else
          f"SCHED_FIFO {PRIORITY}, CPUs pinned")
    true, seen_true = _run(launch_graph, ros_client, tmp_path / "true.bag", "true",
                           "kalman,nn_ff_opt")
    _check(true, seen_true, "kalman")
    true_kept = kept(true, seen_true)
    _check(true, seen_true, "nn_ff_opt", judge_it=true_kept and not FIFO_REFUSED)
    limit = np.abs(true.topic(topics.COMMAND)["me_ref"]).max() + 0.3
    for name in ("kalman", "nn_ff_opt"):
        run, seen = _run(launch_graph, ros_client, tmp_path / f"{name}.bag", name, name)
        both = true_kept and kept(run, seen)
        _check(run, seen, name, judge_it=name == "kalman" or (both and not FIFO_REFUSED))
        me_ref = np.abs(run.topic(topics.COMMAND)["me_ref"]).max()
        print(f"{name} fed back: max |me_ref| {me_ref:.3f} p.u. (true feedback "
              f"{limit - 0.3:.3f}); outside the stops the controller skipped "
              f"{skipped(true):.1%} of the periods with true feedback, {skipped(run):.1%} "
              f"fed back, the plant held its torque for at most {held(true, seen_true):.3f} "
              f"s and {held(run, seen):.3f} s")
        if both:
            assert me_ref <= limit, (name, float(me_ref), float(limit))
        else:
            print(f"the torque bound is not judged: a loop that did not keep its period "
                  f"(more than {KEPT:.0%} skipped) or its commands (a torque held for "
                  f"more than {HELD * 1e3:.0f} ms)")
