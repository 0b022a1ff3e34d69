"""A real-time run whose plant is stopped (SIGSTOP) ten times, and the estimators judged
through the stops: what a real-time loop that overran looks like to an estimator.

``stop_plant(graph, client)`` stops the plant of a running ``closed_loop`` graph for
``STOP`` s at each time of ``STOPS`` (sample time, read from the measurements the client
receives) and returns the newest stamp it had seen at each stop. After the run,
``judge(run, seen, name)`` gives each judged stop's figures for estimator ``name``,
``skipped(run)`` the share of periods the controller missed outside the stops,
``held(run, seen)`` the longest time the plant applied no new command outside them, and
``kept(run, seen)`` whether the loop kept its period and its commands (``KEPT``,
``HELD``): only then does a run say something about the estimator fed back.
(docs/estimator-plugins.md, "Gaps in real time"; ``bench/bench_missed.py`` prints the
figures of every shipped estimator fed back.)
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from twomass_bags.bagio import RunData, read_events
from twomass_common import topics
from twomass_testing.processes import GraphProcess
from twomass_testing.streams import RosClient, Stream

__all__ = ["BOUND", "CHANGES", "HELD", "KEPT", "SETTLED", "STOP", "STOPS", "Gap", "held",
           "judge", "kept", "skipped", "stop_plant"]

# Stop times [s of sample time] on closed_loop, in its steady stretches: away from the
# start ramp and its overshoot (0.1-0.5 s), the load steps (1 s, 3 s) and the reversal
# (2.0-2.5 s), where a change hidden in a gap is one no estimator can see, and where the
# torque after a gap depends on how far into the change it fell (a stop at 0.302 s in
# the ramp kicked me_ref to 1.58 p.u. with correct estimates). A stop that lands in one
# (the stamp was seen late), or next to a trip of the plant's watchdog, is not judged.
STOPS = (0.55, 0.65, 0.8, 1.35, 1.5, 1.65, 1.8, 2.75, 3.4, 3.6)
CHANGES = ((0.1, 0.5), (1.0, 1.2), (2.0, 2.7), (3.0, 3.2))  # s
STOP = 0.030  # s
BOUND = 0.2  # p.u., any valid estimate around a stop
SETTLED = 0.05  # p.u., from 20 ms after a gap ends
# A run kept its period when at most this share of its commands is missing outside
# the stops. Beyond it the machine starved the loop (the torque may then reach its
# limit with true feedback too), which is no verdict on an estimator.
KEPT = 0.02
# ... and when the plant's torque me changed at least every HELD s outside the stops.
# A plant whose torque stays bit for bit the same applied no new command. While the
# watchdog, off, still refused a late controller's commands as stale, about one run in
# ten with SCHED_FIFO held its torque for 0.2-1.8 s at a time (true feedback as well)
# and the loop, open that long, wound the torque up to its limit; the check stays, so
# that commands that do not reach the plant are named and not taken for the estimator.
HELD = 0.05  # s
_TS_NS = 1_000_000
_GAP = 20  # periods: a measurement gap this long or longer is a stop's
_WINDOW_NS = 150 * _TS_NS  # judged after a gap
_SETTLE_NS = 20 * _TS_NS
_AFTER_STOP_NS = 50 * _TS_NS  # the plant's catching up after a stop, not a held torque


@dataclass(frozen=True)
class Gap:
    """One judged stop: the measurement gap it made and the estimator's figures."""

    before_ns: int  # the last stamp before the gap
    end_ns: int  # the first stamp after it
    peak: float  # p.u., max of |w2 - true| and |ms - true| from before_ns to 150 ms after
    settled: float  # p.u., the same from 20 ms after end_ns


def stop_plant(graph: GraphProcess, client: RosClient, stops: tuple[float, ...] = STOPS
               ) -> list[int]:
    """Stop the plant of ``graph`` (connected, real time) at each of ``stops``; the newest
    measurement stamp [ns] the client had seen at each. The plant's command watchdog is
    turned off first: a busy machine delays commands past it, and a torque ramped to
    zero then is no gap of the plant's."""
    meas = client.record(topics.MEASUREMENT, topics.MEASUREMENT_NAMES)
    ok = client.set_parameters("/plant", {"command_timeout": 0})
    assert ok == [(True, "")], ok
    plant = graph.pid_of("/plant")
    seen: list[int] = []
    def reached(t: float) -> Callable[[Stream], bool]:
        return lambda s: len(s) > 0 and s.t_ns[-1] >= t * 1e9

    for t in stops:
        client.wait_for(meas, reached(t), 60.0, f"the run at t = {t} s")
        try:
            os.kill(plant, signal.SIGSTOP)
        except ProcessLookupError:  # the run ended first (the stamp came late): no more
            break
        seen.append(int(meas.t_ns[-1]))
        time.sleep(STOP)
        os.kill(plant, signal.SIGCONT)
    return seen


def stop_gaps(run: RunData, seen: list[int]) -> list[tuple[int, int]]:
    """(stamp before, first stamp after) [ns] of the measurement gaps the stops made: the
    first gap of 20 ms or more after the stamp seen at each stop."""
    t = run.topic(topics.MEASUREMENT).t_ns
    gaps = np.flatnonzero(np.diff(t) >= _GAP * _TS_NS)
    out = []
    for stamp in seen:
        after = gaps[t[gaps] >= stamp]
        if after.size:  # none: the stamp was seen so late that the run had ended
            out.append((int(t[after[0]]), int(t[after[0] + 1])))
    return out


def watchdog_trips(run: RunData) -> list[tuple[float, float]]:
    """(trip, resume + 0.1) [s] of the plant's command watchdog: a machine too busy for
    the loop to keep its period starves the plant of commands, and the torque it then
    ramps to zero is a change no estimator was told of."""
    trips: list[tuple[float, float]] = []
    start = None
    for e in read_events(run.path):
        if e.get("event") == "command_timeout":
            start = float(e["t"])
        elif e.get("event") == "command_resumed" and start is not None:
            trips.append((start, float(e["t"]) + 0.1))
            start = None
    if start is not None:
        trips.append((start, math.inf))
    return trips


def judge(run: RunData, seen: list[int], name: str) -> tuple[list[Gap], list[float]]:
    """Estimator ``name`` around each stop, valid estimates only: the judged gaps, and the
    end times [s] of those left out (next to a load step, the reversal or a watchdog
    trip)."""
    state = run.topic(topics.STATE)
    est = run.topic(topics.estimate_topic(name))
    at = np.searchsorted(state.t_ns, est.t_ns)
    assert (state.t_ns[np.minimum(at, len(state.t_ns) - 1)] == est.t_ns).all(), \
        f"{name}: an estimate without its true sample"
    err = np.maximum(np.abs(est["w2"] - state["w2"][at]), np.abs(est["ms"] - state["ms"][at]))
    valid = np.array([topics.split_estimate_frame(f)[1] for f in est.frame_ids], dtype=bool)
    left_out = (*CHANGES, *watchdog_trips(run))
    judged: list[Gap] = []
    skipped_ends: list[float] = []
    for before, end in stop_gaps(run, seen):
        window = (before, end + _WINDOW_NS)
        if any(window[0] < b * 1e9 and a * 1e9 < window[1] for a, b in left_out):
            skipped_ends.append(end * 1e-9)
            continue
        near = valid & (est.t_ns >= window[0]) & (est.t_ns < window[1])
        late = near & (est.t_ns >= end + _SETTLE_NS)
        assert near.any() and late.any(), f"{name}: no valid estimate after {end * 1e-9:.3f} s"
        judged.append(Gap(before, end, float(err[near].max()), float(err[late].max())))
    return judged, skipped_ends


def skipped(run: RunData) -> float:
    """The share of the run's periods without a command, outside gaps of 20 ms or more
    (the stops)."""
    t = run.topic(topics.COMMAND).t_ns
    missing = np.diff(t) // _TS_NS - 1
    return float(missing[missing < _GAP].sum() / max((t[-1] - t[0]) // _TS_NS, 1))


def held(run: RunData, seen: list[int]) -> float:
    """The longest time [s] the plant's torque me stayed exactly the same, outside the
    stops (from the stamp before each gap to 50 ms after its end) and off the converter's
    limit (a torque held at me_max is one the loop asked for, not a command lost)."""
    state = run.topic(topics.STATE)
    t, me = state.t_ns, state["me"]
    changed = np.flatnonzero(np.diff(me) != 0) + 1
    if changed.size < 2:
        return float((t[-1] - t[0]) * 1e-9)
    starts, ends = t[changed[:-1]], t[changed[1:]]
    me_max = float(run.info.get("plant", {}).get("me_max", math.inf))
    off_limit = np.abs(me[changed[:-1]]) < 0.99 * me_max
    lengths = (ends - starts).astype(float)
    for before, end in stop_gaps(run, seen):  # the part of a hold inside a stop is the stop's
        lengths -= np.clip(np.minimum(ends, end + _AFTER_STOP_NS) - np.maximum(starts, before),
                           0, None)
    lengths = lengths[off_limit]
    return float(lengths.max() * 1e-9) if lengths.size else 0.0


def kept(run: RunData, seen: list[int]) -> bool:
    """Whether the loop kept its period (``KEPT``) and the plant its commands (``HELD``)."""
    return skipped(run) <= KEPT and held(run, seen) <= HELD
