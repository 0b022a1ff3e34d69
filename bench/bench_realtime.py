"""Real-time mode at 1 kHz: missed deadlines and period jitter per node, with and without
SCHED_FIFO priority, CPU pinning and the collector kept out of the periods.

The default graph (plant, reference, controller, two estimator nodes, one of them fed
back, recorder), each node its own process, ``--mode realtime`` at Ts = 1 ms. Each
variant is one run of the scenario; the figures are each node's last /diagnostics
report (periods, missed deadlines and their share, |period - Ts| p50/p99/max).

    .venv/bin/python bench/bench_realtime.py [--scenario closed_loop] [--priority 80]

Under each table, what the loop did (from the bag): periods measured, commands, watchdog
trips and the largest torque command (plant, reference, controller and recorder alone,
keeping their period on closed_loop, commanded at most 1.02 p.u.).

Variants: ``plain`` (normal scheduling, automatic collector), ``idle gc`` (collections
only in idle time between periods, the default of real-time runs), ``priority + pinning``
(SCHED_FIFO priority and the automatic CPU plan: plant and reference on CPU 0,
controller and estimators on CPU 1). The load average is printed with each run: other
work on the 2 cores moves these figures more than anything here.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

from twomass_bringup.launcher import run_graph
from twomass_estimators import registry
from twomass_sim.runconfig import resolve

TARGET_MISSED = 0.1  # % of periods
TARGET_P99 = 100.0  # us


def _estimators() -> tuple[str, str]:
    """Two estimators; the first feeds the controller back."""
    have = registry.available()
    for pair in (("nn_ff", "kalman"), ("luenberger", "kalman"), ("linear", "luenberger")):
        if all(p in have for p in pair):
            return pair
    raise SystemExit(f"bench_realtime: needs two estimators, registered: {have}")


def _loop(bag: Path, samples: int) -> str:
    """What the loop did, read from its bag: the plant's periods measured, the commands
    the controller answered them with, the watchdog's trips, and the largest torque
    command (a starved loop rings and runs into the converter limit)."""
    from twomass_bags.bagio import read_events, read_run
    from twomass_common import topics

    run = read_run(bag)
    meas = run.topic(topics.MEASUREMENT).t_ns.size
    cmd = run.topic(topics.COMMAND)
    trips = sum(e.get("event") == "command_timeout" for e in read_events(bag))
    me = float(np.abs(cmd["me_ref"]).max()) if cmd.t_ns.size else float("nan")
    return (f"loop: {meas} of {samples} periods measured, {cmd.t_ns.size} commands "
            f"({100 * cmd.t_ns.size / max(meas, 1):.1f} %), {trips} watchdog trips, "
            f"max |me_ref| {me:.3f} p.u.")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    """Run each variant once and print its per-node table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="closed_loop")
    ap.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority")
    ap.add_argument("--only", choices=("plain", "idle", "rt"), help="run one variant")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 100))
    ests = _estimators()
    cfg = resolve(scenario=args.scenario, plant="rig", feedback=ests[0], estimators=ests)
    work = Path(tempfile.mkdtemp(prefix="bench-realtime-"))
    print(f"graph default: plant, reference, controller (feedback {ests[0]}), estimators "
          f"{', '.join(ests)}, recorder; scenario {args.scenario}, realtime, Ts = 1 ms; "
          f"{len(os.sched_getaffinity(0))} CPUs")
    print(f"target: < {TARGET_MISSED} % missed deadlines, p99 jitter < {TARGET_P99:g} us "
          "per node")
    variants = [("plain", {"gc": "auto"}), ("idle", {"gc": "idle"}),
                ("rt", {"gc": "idle", "priority": args.priority, "cpus": "auto"})]
    names = {"plain": "plain (normal scheduling, automatic gc)",
             "idle": "idle gc (normal scheduling)",
             "rt": f"priority + pinning (SCHED_FIFO {args.priority}, --cpus auto, idle gc)"}
    for tag, kw in variants:
        if args.only and tag != args.only:
            continue
        os.environ["TWOMASS_GC"] = str(kw["gc"])
        load0 = _load()
        res = run_graph(cfg, scenario=args.scenario, mode="realtime",
                        record=str(work / f"{tag}.bag"), say=lambda _s: None,
                        realtime_priority=int(kw.get("priority", 0)),
                        cpus=str(kw["cpus"]) if "cpus" in kw else None)
        if res.code != 0:
            raise SystemExit(f"bench_realtime: {tag}: {res.message} (logs {res.logs})")
        print(f"\n{names[tag]}   load before {load0}, after {_load()}")
        print(f"   {'node':28s} {'periods':>8s} {'missed':>7s} {'share':>8s} {'p50 us':>8s} "
              f"{'p99 us':>8s} {'max us':>9s}")
        for name, d in sorted(res.diagnostics.items()):
            share = float(d["missed_share"]) * 100
            ok = share < TARGET_MISSED and float(d["jitter_p99_us"]) < TARGET_P99
            print(f"   {name:28s} {d['ticks']:>8s} {d['missed']:>7s} {share:7.2f}% "
                  f"{d['jitter_p50_us']:>8s} {d['jitter_p99_us']:>8s} "
                  f"{d['jitter_max_us']:>9s}{'' if ok else '  (over target)'}")
        print(f"   {_loop(work / f'{tag}.bag', res.samples)}")
    print(f"\nbags in {work}")


if __name__ == "__main__":
    main()
