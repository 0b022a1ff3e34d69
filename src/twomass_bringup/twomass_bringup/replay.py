"""``twomass bag replay``: a recorded run played into estimator nodes, estimates recorded alongside.

Open loop, lossless: every measurement of the bag goes to running ``twomass-estimator``
processes over DDS and the next ones follow only while fewer than ``window`` samples
await their estimates, so a slow estimator slows the replay instead of losing data.
The output bag holds the source bag's messages (estimate topics of the replayed names
replaced) and one ``/twomass/estimate/<name>`` message per measurement, logged at the
measurement's time: the same layout as a simulated run with those estimators.
"""

from __future__ import annotations

import collections
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twomass_bags.bagio import open_tolerant
from twomass_bags.codec import typestore
from twomass_bags.writer import BagRecorder
from twomass_common import topics
from twomass_common.errors import BagError

__all__ = ["replay"]

WINDOW = 32  # samples in flight; the estimator nodes keep 50 of history


def _stamp(raw: bytes | memoryview) -> int:
    """Header stamp [ns] of a JointState's CDR bytes (sec, nanosec after the 4-byte header)."""
    sec = int.from_bytes(raw[4:8], "little", signed=True)
    return sec * 1_000_000_000 + int.from_bytes(raw[8:12], "little")


def _estimator_command(name: str, *, model: str | None, preset: str) -> list[str]:
    exe = shutil.which("twomass-estimator") or str(Path(sys.executable).parent /
                                                   "twomass-estimator")
    argv = [exe, "--ros-args", "-p", f"estimator:={name}", "-p", f"preset:={preset}",
            "-r", f"__node:=estimator_{name}"]
    if model:
        argv += ["-p", f"model:={model}"]
    return argv


def _run_info(reader: Any) -> dict[str, Any]:
    for conn, _t, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == topics.RUN_INFO]):
        try:
            msg: Any = typestore().deserialize_cdr(raw, conn.msgtype)
            return dict(json.loads(msg.data))
        except (ValueError, TypeError, AttributeError):
            return {}
    return {}


class _Replayer:
    """The in-process node side: publish measurements, collect estimates by stamp."""

    def __init__(self, names: Sequence[str]) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        rclpy.init()
        self.node = rclpy.create_node("twomass_replay")
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = self.node.create_publisher(JointState, topics.MEASUREMENT, qos)
        self.got: dict[str, dict[int, bytes]] = {n: {} for n in names}
        self.subs = [self.node.create_subscription(
            JointState, topics.estimate_topic(n), self._collector(n), qos, raw=True)
            for n in names]

    def _collector(self, name: str) -> Any:
        got = self.got[name]

        def on_estimate(raw: bytes) -> None:
            got[_stamp(raw)] = raw

        return on_estimate

    def spin(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def ready(self, n: int) -> bool:
        return (self.pub.get_subscription_count() >= n
                and all(s.get_publisher_count() > 0 for s in self.subs))

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown()


def _stop(procs: Sequence[subprocess.Popen[str]]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _failure(name: str, proc: subprocess.Popen[str]) -> str:
    err = (proc.stderr.read() if proc.stderr else "").strip().splitlines()
    last = err[-1] if err else f"exit code {proc.returncode}"
    return f"estimator node {name!r} stopped: {last}"


def replay(bag: str | Path, out: str | Path, names: Sequence[str], *, model: str | None = None,
           preset: str | None = None, timeout: float = 10.0, storage: str = "mcap",
           window: int = WINDOW) -> dict[str, int]:
    """Replay ``bag``'s measurements into estimator nodes; write ``out``; counts per topic."""
    if not names:
        raise BagError("replay: no estimator names given (expected e.g. --estimators kalman)")
    if len(set(names)) != len(names):
        raise BagError(f"replay: estimator names repeat: {', '.join(names)}")
    reader = open_tolerant(bag)  # a damaged chunk costs its samples, not the replay
    for line in getattr(reader, "damage", []):
        print(f"warning: bag '{bag}': {line}; replaying the intact rest", file=sys.stderr)
    try:
        if not any(c.topic == topics.MEASUREMENT for c in reader.connections):
            have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
            raise BagError(f"bag '{bag}': missing topic {topics.MEASUREMENT} (has: {have})")
        info = _run_info(reader)
        preset = preset or str(info.get("preset") or "rig")
        replaced = {topics.estimate_topic(n) for n in names}
        conns = [c for c in reader.connections if c.topic not in replaced]
        rec = BagRecorder(out, storage=storage)
        ok = False
        try:
            for c in conns:
                rec.add(c.topic, c.msgtype, qos=getattr(c.ext, "offered_qos_profiles", []))
            for n in names:
                rec.add(topics.estimate_topic(n), topics.JOINT_STATE)
            models = info.get("models") if isinstance(info.get("models"), dict) else {}
            # A damaged bag is replayed stretch by stretch of unbroken samples, with fresh
            # estimator nodes after each gap (lockstep nodes wait for every sample).
            for part in getattr(reader, "stretches", lambda: [reader])():
                _drive(part, conns, rec, names, model=model, models=models or {},
                       preset=preset, timeout=timeout, window=max(1, window))
            ok = True
        finally:
            try:
                counts = rec.close()
            except BagError:
                if ok:
                    raise
                counts = {}
            if not ok:
                shutil.rmtree(out, ignore_errors=True)
    finally:
        reader.close()
    return counts


def _drive(reader: Any, conns: list[Any], rec: BagRecorder, names: Sequence[str], *,
           model: str | None, models: dict[str, Any], preset: str, timeout: float,
           window: int) -> None:
    """Start the estimator processes and run the windowed lockstep over the bag."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    procs = {n: subprocess.Popen(
        _estimator_command(n, model=model or models.get(n) or None, preset=preset),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        for n in names}
    node = _Replayer(names)
    try:
        _wait_ready(node, procs, timeout)
        pending: collections.deque[tuple[Any, int, bytes, int | None]] = collections.deque()
        in_flight = 0
        est_topics = [(n, topics.estimate_topic(n)) for n in names]

        def drain(block: bool) -> int:
            """Write out the head of the queue as far as its estimates are in."""
            nonlocal in_flight
            deadline = time.monotonic() + timeout
            while pending:
                conn, t_log, raw, stamp = pending[0]
                if stamp is not None:
                    missing = [n for n in names if stamp not in node.got[n]]
                    if missing:
                        if not block:
                            return in_flight
                        if time.monotonic() > deadline:
                            _check_alive(procs)
                            raise BagError(f"replay: no estimate from {', '.join(missing)} "
                                           f"for t = {stamp / 1e9:.4f} s within {timeout} s")
                        node.spin(0.005)
                        continue
                pending.popleft()
                rec.write(conn.topic, t_log, raw)
                if stamp is not None:
                    for n, topic in est_topics:
                        rec.write(topic, t_log, node.got[n].pop(stamp))
                    in_flight -= 1
                    deadline = time.monotonic() + timeout
            return in_flight

        for conn, t_log, data in reader.messages(connections=conns):
            raw = bytes(data)
            stamp = None
            if conn.topic == topics.MEASUREMENT:
                stamp = _stamp(raw)
                node.pub.publish(raw)
                in_flight += 1
            pending.append((conn, t_log, raw, stamp))
            node.spin(0)
            drain(block=in_flight >= window)
        drain(block=True)
    finally:
        node.close()
        _stop(list(procs.values()))


def _check_alive(procs: dict[str, subprocess.Popen[str]]) -> None:
    for n, p in procs.items():
        if p.poll() is not None:
            raise BagError(_failure(n, p))


def _wait_ready(node: _Replayer, procs: dict[str, subprocess.Popen[str]],
                timeout: float) -> None:
    """Wait until every estimator node is matched both ways, or one of them died."""
    deadline = time.monotonic() + max(timeout, 15.0)  # discovery alone takes ~2-3 s here
    while not node.ready(len(procs)):
        _check_alive(procs)
        if time.monotonic() > deadline:
            raise BagError(f"replay: estimator nodes {', '.join(procs)} not connected "
                           f"after {max(timeout, 15.0):.0f} s")
        node.spin(0.05)
