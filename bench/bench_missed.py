"""Missed samples in real time: every shipped estimator fed back through ten 30 ms stops.

The real-time ``closed_loop`` graph on the rig preset (plant, reference, controller, the
estimator fed back, recorder), with SCHED_FIFO and the automatic CPU plan where the
machine permits them (``--plain``: normal scheduling). The plant is stopped with
SIGSTOP for 30 ms ten times (``twomass_testing.stops``), first under true feedback (the
torque it commands is the reference), then with each estimator fed back. Per
estimator: the worst peak of |w2 - true| and |ms - true| around a stop and the worst from
20 ms after one (targets 0.2 and 0.05 p.u.), max |me_ref| against true feedback's (at
most 0.3 p.u. above it), and the share of periods the controller missed outside the
stops and the longest time the plant held its torque (a run above 2 % or 50 ms kept
neither its period nor its commands: the machine, not the estimator). "stops": those
judged (a stop next to a load step or the reversal is not; the last may come after the
run's end when the stamps reach this process late).

    .venv/bin/python bench/bench_missed.py [--estimators kalman,nn_ff_opt] [--plain]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

from twomass_bags.bagio import RunData, read_run
from twomass_bringup.scheduling import rt_refusal
from twomass_common import topics
from twomass_estimators import registry
from twomass_testing import GraphProcess, RosClient
from twomass_testing.stops import BOUND, SETTLED, held, judge, kept, skipped, stop_plant

SHIPPED = ("kalman", "kalman_adaptive", "luenberger", "linear", "nn_ff", "nn_ff_opt",
           "nn_cf", "nn_ff_robust", "nn_cf_robust", "nn_plus")
PRIORITY = 80


def _run(work: Path, client: RosClient, feedback: str, estimators: str,
         fifo: bool) -> tuple[RunData, list[int]]:
    bag = Path(tempfile.mkdtemp(prefix=f"{feedback}-", dir=work)) / "run.bag"
    args = ["--scenario", "closed_loop", "--plant", "rig", "--feedback", feedback,
            "--estimators", estimators, "--mode", "realtime", "--record", str(bag)]
    if fifo:
        args += ["--realtime-priority", str(PRIORITY), "--cpus", "auto"]
    g = GraphProcess(args, dict(os.environ), cwd=work)
    try:
        g.wait_connected()
        seen = stop_plant(g, client)
        code = g.wait(timeout=120)
    finally:
        g.stop()
    if code != 0:
        raise SystemExit(f"bench_missed: the run fed back by {feedback} ended with {code}:\n"
                         f"{g.output}")
    return read_run(bag), seen


def main() -> None:
    """Run true feedback, then each estimator fed back; print one line each."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--estimators", default=",".join(SHIPPED))
    ap.add_argument("--plain", action="store_true", help="normal scheduling, no pinning")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 100))
    have = registry.available()
    names = [n for n in args.estimators.split(",") if n in have]
    refused = "" if args.plain else rt_refusal(PRIORITY)
    fifo = not args.plain and not refused
    print(f"scheduling: {f'SCHED_FIFO {PRIORITY}, CPUs pinned' if fifo else 'normal'}"
          f"{f' (SCHED_FIFO refused: {refused})' if refused else ''}; load average "
          f"{os.getloadavg()[0]:.2f}")
    work = Path(tempfile.mkdtemp(prefix="bench-missed-"))
    client = RosClient(int(os.environ["ROS_DOMAIN_ID"]))
    try:
        true, seen_true = _run(work, client, "true", "kalman", fifo)
        limit = float(np.abs(true.topic(topics.COMMAND)["me_ref"]).max())
        print(f"true feedback: max |me_ref| {limit:.3f} p.u., skipped {skipped(true):.1%}, "
              f"torque held {held(true, seen_true) * 1e3:.0f} ms at most")
        print(f"{'fed back':16s} {'stops':>5s} {'peak':>6s} {'settled':>7s} "
              f"{'max|me_ref|':>11s} {'skipped':>7s} {'held':>6s}  verdict")
        for name in names:
            run, seen = _run(work, client, name, name, fifo)
            gaps, _ = judge(run, seen, name)
            peak = max((g.peak for g in gaps), default=float("nan"))
            settled = max((g.settled for g in gaps), default=float("nan"))
            me_ref = float(np.abs(run.topic(topics.COMMAND)["me_ref"]).max())
            ok = peak < BOUND and settled < SETTLED and me_ref <= limit + 0.3
            verdict = ("ok" if ok else "MISSED") + (
                "" if kept(run, seen) else " (the loop kept neither its period nor its commands)")
            print(f"{name:16s} {len(gaps):5d} {peak:6.3f} {settled:7.3f} {me_ref:11.3f} "
                  f"{skipped(run):7.1%} {held(run, seen) * 1e3:4.0f} ms  {verdict}", flush=True)
    finally:
        client.close()
    print(f"bags in {work}")


if __name__ == "__main__":
    main()
