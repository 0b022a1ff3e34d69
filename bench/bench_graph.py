"""Speed of the node graph: real-time factor, per-hop latency, real-time jitter.

Lockstep at Ts = 1 ms with plant + reference + controller + two estimator nodes (one of
them feeding the controller) + recorder, each its own process. Prints

1. the real-time factor of the lockstep run (and without the recorder, with the
   critical path in one process (``--graph fast``), and without sim time, to show what
   each costs);
2. the latency of each hop, from a probe process that stamps every message's arrival
   with the system-wide monotonic clock (so the differences between topics are the
   hops; the probe itself adds one subscriber to each topic);
3. in real-time mode at 1 ms, each node's p99 period jitter and share of missed
   deadlines from /diagnostics.

Run with ``.venv/bin/python bench/bench_graph.py [--scenario closed_loop]``. The
machine has 2 cores that other work may share: the load average is printed too.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from twomass_bringup.launcher import run_graph
from twomass_common import topics
from twomass_estimators import registry
from twomass_sim.runconfig import resolve

HERE = Path(__file__).resolve().parent
NO_SIM_TIME = """\
name: no_sim_time
nodes:
  plant: {executable: twomass-plant}
  reference: {executable: twomass-reference, parameters: {use_sim_time: false}}
  controller: {executable: twomass-controller, parameters: {use_sim_time: false}}
  estimator_{estimator}: {executable: twomass-estimator, parameters: {use_sim_time: false}}
  recorder: {executable: twomass-recorder}
"""
# The recorder stays on sim time: only there does it report how far it has written, which
# a lockstep plant recording the run waits on (without it the plant stops the run after
# 10 s, "the recorder wrote nothing").


def _estimators() -> tuple[str, str]:
    """Two estimators; the first feeds the controller back."""
    have = registry.available()
    for pair in (("nn_ff", "kalman"), ("luenberger", "kalman"), ("linear", "luenberger")):
        if all(p in have for p in pair):
            return pair
    raise SystemExit(f"bench_graph: needs two estimators, registered: {have}")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _launch(scenario: str, ests: tuple[str, str], work: Path, tag: str, *,
            mode: str = "lockstep", record: bool = True, graph: str = "default"):  # type: ignore[no-untyped-def]
    cfg = resolve(scenario=scenario, plant="rig", feedback=ests[0], estimators=ests)
    res = run_graph(cfg, scenario=scenario, graph=graph, mode=mode,
                    record=str(work / f"{tag}.bag") if record else None, say=lambda _s: None)
    if res.code != 0:
        raise SystemExit(f"bench_graph: {tag}: {res.message} (logs {res.logs})")
    return res


def _hops(npz: Path, ests: tuple[str, str], Ts_ns: int) -> list[tuple[str, np.ndarray]]:
    """Per-sample latencies [us] of each hop from the probe's arrival times."""
    d = np.load(npz)

    def arrivals(topic: str) -> dict[int, int]:
        return dict(zip(d[f"{topic}.stamp"].tolist(), d[f"{topic}.arrival"].tolist(),
                        strict=True))

    A = {t: arrivals(t) for t in (topics.CLOCK, topics.REFERENCE, topics.MEASUREMENT,
                                  topics.STATE, topics.COMMAND,
                                  *(topics.estimate_topic(e) for e in ests))}
    ks = sorted(A[topics.MEASUREMENT])[10:-10]  # leave out the start and the end

    def hop(a: str, b: str, shift: int = 0) -> np.ndarray:
        return np.array([(A[b][k + shift] - A[a][k]) / 1e3 for k in ks
                         if k in A[a] and k + shift in A[b]])

    fb = topics.estimate_topic(ests[0])
    last_in = np.array([(A[topics.COMMAND][k] - max(A[topics.REFERENCE][k],
                                                     A[topics.MEASUREMENT][k], A[fb][k])) / 1e3
                        for k in ks if all(k in A[t] for t in (topics.COMMAND,
                                                                topics.REFERENCE, fb))])
    return [
        ("plant: command(k) -> measurement(k+1)", hop(topics.COMMAND, topics.MEASUREMENT,
                                                      Ts_ns)),
        ("reference: clock(k) -> reference(k)", hop(topics.CLOCK, topics.REFERENCE)),
        (f"estimator {ests[0]}: measurement(k) -> estimate(k)",
         hop(topics.MEASUREMENT, fb)),
        (f"estimator {ests[1]}: measurement(k) -> estimate(k)",
         hop(topics.MEASUREMENT, topics.estimate_topic(ests[1]))),
        ("controller: last input(k) -> command(k)", last_in),
        ("whole sample: measurement(k) -> measurement(k+1)",
         hop(topics.MEASUREMENT, topics.MEASUREMENT, Ts_ns)),
    ]


def main() -> None:
    """Run the three measurements and print them."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="closed_loop")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 100))
    ests = _estimators()
    work = Path(tempfile.mkdtemp(prefix="bench-graph-"))
    print(f"graph: plant, reference, controller (feedback {ests[0]}), estimators "
          f"{', '.join(ests)}, recorder; scenario {args.scenario}, preset rig, Ts = 1 ms")
    print(f"load average before: {_load()} (2 cores)")

    print("\n1. lockstep real-time factor")
    # "graph fast": plant, reference, controller and the fed-back estimator share one
    # process (ros_ws/graphs/fast.yaml), the rest as in the full graph.
    for tag, kw in (("full graph", {}), ("without recorder", {"record": False}),
                    ("graph fast (shared process)", {"graph": "fast"})):
        res = _launch(args.scenario, ests, work, tag.replace(" ", "_"), **kw)  # type: ignore[arg-type]
        print(f"   {tag:28s} {res.rtf:5.2f}x real time ({res.samples} samples in "
              f"{res.wall:.2f} s)  load {_load()}")
    nosim = work / "no_sim_time.yaml"
    nosim.write_text(NO_SIM_TIME)
    res = _launch(args.scenario, ests, work, "no_sim", graph=str(nosim))
    print(f"   {'without use_sim_time':28s} {res.rtf:5.2f}x real time ({res.samples} samples "
          f"in {res.wall:.2f} s)  load {_load()}")

    print("\n2. per-hop latency, lockstep, full graph + probe [us]")
    npz = work / "probe.npz"
    probe_topics = [topics.CLOCK, topics.REFERENCE, topics.MEASUREMENT, topics.STATE,
                    topics.COMMAND, *(topics.estimate_topic(e) for e in ests)]
    probe = subprocess.Popen([sys.executable, str(HERE / "graph_probe.py"), str(npz),
                              *probe_topics], stdout=subprocess.PIPE, text=True)
    assert probe.stdout is not None
    probe.stdout.readline()
    time.sleep(1.0)  # discovery of the probe before the graph starts
    res = _launch(args.scenario, ests, work, "probed")
    probe.send_signal(signal.SIGINT)
    probe.wait(timeout=30)
    print(f"   (this run: {res.rtf:.2f}x real time)")
    print(f"   {'hop':52s} {'median':>8s} {'p90':>8s} {'p99':>8s}")
    for name, v in _hops(npz, ests, 1_000_000):
        if v.size:
            print(f"   {name:52s} {np.median(v):8.0f} {np.percentile(v, 90):8.0f} "
                  f"{np.percentile(v, 99):8.0f}")

    print("\n3. real-time mode at 1 ms (from /diagnostics)")
    res = _launch(args.scenario, ests, work, "realtime", mode="realtime")
    print(f"   {'node':24s} {'periods':>8s} {'missed':>8s} {'share':>8s} {'p50 us':>8s} "
          f"{'p99 us':>8s} {'max us':>9s}")
    for name, d in sorted(res.diagnostics.items()):
        print(f"   {name:24s} {d['ticks']:>8s} {d['missed']:>8s} "
              f"{float(d['missed_share']) * 100:7.2f}% {d['jitter_p50_us']:>8s} "
              f"{d['jitter_p99_us']:>8s} {d['jitter_max_us']:>9s}")
    print(f"\nload average after: {_load()}; bags and logs in {work}")


if __name__ == "__main__":
    main()
