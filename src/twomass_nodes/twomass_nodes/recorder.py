"""``twomass-recorder``: record every topic (or a chosen list) into a rosbag2 bag, CDR as received.

Parameters: ``output`` (bag folder, required), ``topics`` (string array, empty = all
topics, found again every ``discovery_period``), ``topic_prefixes`` (topics that begin
with one of them are recorded too, also when they appear later), ``storage`` (mcap | sqlite3),
``compress`` (zstd chunks, MCAP only), ``flush_period`` (s, bound on what a kill loses),
``run_id`` (the run to record: another run's record on /twomass/run_info is an error).
SIGINT or SIGTERM closes the bag; the message count per topic goes to stdout.
"""

from __future__ import annotations

import importlib
import json
import math
import struct
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    NameValidationException,
    ParameterException,
)
from rclpy.executors import Executor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_topic_name import validate_topic_name
from rosbags.interfaces import Qos
from rosgraph_msgs.msg import Clock as ClockMsg

from twomass_bags.info import MISSED_KEY
from twomass_bags.writer import DEFAULT_FLUSH_PERIOD, BagRecorder, make_qos
from twomass_common import topics
from twomass_common.errors import BagError, ConfigError, TwomassError
from twomass_common.files import os_reason
from twomass_nodes import dataplane
from twomass_nodes.executor import run_nodes, spin_until
from twomass_nodes.params import declare_value, refuse_undeclared_overrides
from twomass_nodes.qos import CLOCK_QOS
from twomass_nodes.sample_node import PUBLISHED
from twomass_nodes.simtime import drop_clock_subscription
from twomass_nodes.wire import clock_bytes, stamp_ns

__all__ = ["RecorderNode", "main", "message_class"]

# Infrastructure topics every node has; recorded only when asked for by name.
_SKIPPED = ("/rosout", "/parameter_events", topics.RECORDED)
# Measurements between two progress reports in lockstep: often enough for the plant's
# window (RECORDER_WINDOW samples), rare enough to cost nothing.
PROGRESS_EVERY = 50
# s a stopped recording waits for samples counted as published but still in flight
# (1 s left 82 of them on the way, behind a busy suite); it waits only while some are owed.
DRAIN_GRACE = 3.0
# A stopped recording first takes what its readers already hold (the other nodes have
# had their last samples acknowledged before they exited): until no message came for
# DRAIN_QUIET s, at most DRAIN_MOST s.
DRAIN_QUIET = 0.05
DRAIN_MOST = 1.0
_DEPTH = 1000  # messages a subscription may queue while the bag flushes
# s between two takes of what the subscriptions hold (compiled taker): a few samples a
# topic each time, well inside the plant's lockstep window (RECORDER_WINDOW samples).
TAKE_PERIOD = 0.005
_MOST = 100_000  # messages one take hands over at most
# Types whose CDR starts with a stamp (std_msgs/Header or builtin_interfaces/Time).
_STAMP_FIRST = frozenset({"sensor_msgs/msg/JointState", "rosgraph_msgs/msg/Clock",
                          "diagnostic_msgs/msg/DiagnosticArray"})
_STAMP = struct.Struct("<iI")


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _offered_qos(info: TopicEndpointInfo) -> Qos:
    """A publisher's offered QoS in the form metadata.yaml keeps."""
    q = info.qos_profile
    return make_qos(history=int(q.history), depth=int(q.depth), reliability=int(q.reliability),
                    durability=int(q.durability), deadline_ns=q.deadline.nanoseconds,
                    lifespan_ns=q.lifespan.nanoseconds, liveliness=int(q.liveliness),
                    lease_ns=q.liveliness_lease_duration.nanoseconds,
                    avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions)


def _type_hash(info: TopicEndpointInfo) -> str | None:
    """RIHS01 string of a publisher's type hash, if rclpy reports one."""
    h = getattr(info, "topic_type_hash", None)
    text = str(h) if h is not None else ""  # rclpy.type_hash.TypeHash prints as RIHS01_...
    return text if text.startswith("RIHS01_") else None


def _subscription_qos(pubs: Sequence[TopicEndpointInfo]) -> QoSProfile:
    """QoS that matches every publisher: reliable / transient local only when all offer it."""
    reliable = bool(pubs) and all(
        p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
    latched = bool(pubs) and all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class RecorderNode(Node):
    """Subscribes raw to the topics it finds and hands the bytes to a ``BagRecorder``."""

    def __init__(self, **kwargs: Any) -> None:
        """Read the parameters, open the bag and start discovering topics."""
        super().__init__("twomass_recorder", **kwargs)
        output = str(declare_value(self, "output", "", "new bag folder to record into"))
        wanted = list(self._declare_topics() or [])
        storage = str(declare_value(self, "storage", "mcap", "bag storage",
                                    choices=("mcap", "sqlite3")))
        compress = bool(declare_value(self, "compress", True, "zstd chunks (MCAP only)"))
        flush = float(declare_value(self, "flush_period", DEFAULT_FLUSH_PERIOD,
                                    "most seconds between two flushes of the bag", unit="s",
                                    lo=1e-3, hi=3600.0))
        discovery = float(declare_value(self, "discovery_period", 0.5, "seconds between two "
                                        "looks for new topics", unit="s", lo=1e-3, hi=3600.0))
        # Topics that appear while the run goes on (an estimator started into it), as
        # ``ros2 bag record -a`` picks them up.
        self.prefixes = tuple(str(t) for t in declare_value(
            self, "topic_prefixes", [""], "topics that begin with one of these are recorded "
            "too, also when they appear later (empty: none)") or [] if t)
        # Set by the launcher: the run record of any other run is refused.
        self.run_id = str(declare_value(
            self, "run_id", "", "the run to record: a /twomass/run_info record of another "
            "run ends the recording with an error (empty: any run)"))
        self.failure = ""
        self._stopping = False
        self.published: dict[str, int] = {}  # real time: samples published, per topic
        # What was published, and what the bag held, when the count of a topic was first
        # seen with a sample of it in the bag: a recording that joins a running graph
        # (``bag record``) owes only what was published after that. One the launcher
        # started (run_id set) was up before the run and owes everything.
        self._published_base: dict[str, tuple[int, int]] = {}
        self._counts_frozen = False
        if not output:
            raise BagError("recorder: parameter 'output' is empty (expected a new bag folder)")
        self.wanted = [self._full_topic_name(t) for t in wanted if t]
        refuse_undeclared_overrides(self)  # before the bag exists: nothing half-made
        self.bag = BagRecorder(output, storage=storage, compress=compress, flush_period=flush)
        self._subs: dict[str, Any] = {}
        # Subscriptions in compiled code where it is built: the recorder wants the bytes,
        # and rclpy's executor would wake it once per message (about a third of a core
        # for a graph at 1 kHz); a timer takes what they hold instead.
        self._taker: Any = dataplane.Taker(self) if dataplane.AVAILABLE else None
        self._handlers: list[Callable[[bytes, int], None]] = []
        self._warned: set[str] = set()
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        # Lockstep: how far the recording got, for the plant to wait on.
        self._progress = self.create_publisher(ClockMsg, topics.RECORDED, CLOCK_QOS) \
            if self._sim_time else None
        self._stamp_ns = 0
        if self._sim_time:
            # Sim time comes from the recorded messages' own stamps (every sample topic
            # carries t_k), not from rclpy's /clock subscription: one DDS delivery and
            # one Python callback less per sample on a graph that is CPU bound.
            drop_clock_subscription(self)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Wall-clock timers: with use_sim_time and no /clock yet, sim timers never fire.
        self.create_timer(discovery, self._discover, clock=steady)
        self.create_timer(min(flush / 2, 0.25), self.bag.poll, clock=steady)
        if self._taker is not None:
            self.create_timer(TAKE_PERIOD, self._take, clock=steady)
        self._discover()

    def spin(self, executor: Executor) -> int:
        """Record until SIGINT/SIGTERM or a failure, then close the bag; the exit code."""
        why = ""
        try:
            spin_until(executor, lambda: self._stopping or bool(self.failure), math.inf)
            if not self.failure:
                self._drain(executor)
            if not self.failure and self.missed():
                # Stopped while the graph runs: samples counted as published may still be
                # on their way. The counts stay as they are; what is owed has a moment.
                self._counts_frozen = True
                spin_until(executor, lambda: not self.missed(), DRAIN_GRACE)
            why = self.failure
        except TwomassError as exc:
            why = str(exc)  # a failed disk: what came before it stays in the bag
        except OSError as exc:  # a write outside the bag's guard (the disk, mostly)
            why = f"recorder: cannot write ({os_reason(exc)})"
        finally:
            code = self._close(why)
        return code

    def _drain(self, executor: Executor) -> None:
        """Take what the subscriptions hold already, until they are quiet."""
        def taken() -> int:
            return sum(self.bag.counts.values())

        end = time.monotonic() + DRAIN_MOST
        while time.monotonic() < end:
            before = taken()
            if not spin_until(executor, lambda: taken() != before, DRAIN_QUIET):  # noqa: B023
                return

    def request_stop(self) -> None:
        """End the recording soon (called from a signal handler)."""
        self._stopping = True

    def flush(self, timeout: float) -> None:
        """Nothing to wait for: the recorder publishes only its progress."""

    def _close(self, failure: str) -> int:
        """Close the bag and print its counts; 2 if the recording or the close failed.

        The error comes last, after the counts: the launcher quotes the last lines.
        """
        error = failure
        missed = self.missed()
        if missed:
            self.bag.set_custom_data(MISSED_KEY, json.dumps(missed, sort_keys=True))
            error = error or (f"recorder: missed {sum(missed.values())} samples the graph "
                              "published (" + ", ".join(f"{t} {n}" for t, n in missed.items())
                              + "); 'twomass bag info' lists them")
        try:
            self.bag.close()
        except TwomassError as exc:
            error = error or str(exc)
        _report(self.bag)
        if error:
            print(f"twomass: error: {error}", file=sys.stderr, flush=True)
        return 2 if error else 0

    def _declare_topics(self) -> list[str]:
        """The ``topics`` string array; a value of another type is a ConfigError."""
        try:
            value = self.declare_parameter("topics", [""], ParameterDescriptor(
                description="topics to record (empty: every topic, found again every "
                "discovery_period)")).value
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as exc:
            raise ConfigError(f"parameter '{self.get_name()}.topics': {exc} (expected a "
                              "list of topic names)") from None
        if not isinstance(value, (list, tuple)) or not all(isinstance(t, str) for t in value):
            raise ConfigError(f"parameter '{self.get_name()}.topics' = {value!r}: expected a "
                              "list of topic names")
        return list(value)

    def _full_topic_name(self, topic: str) -> str:
        """``topic`` expanded as the node's subscriptions would; a bad name is refused."""
        try:
            validate_topic_name(topic)
            full = self.resolve_topic_name(topic)
            validate_full_topic_name(full)
        except (NameValidationException, _rclpy.RCLError) as exc:
            why = " ".join(str(exc).split()).split(", at /")[0]
            raise ConfigError(f"topic {topic!r} is not a valid ROS topic name ({why}; "
                              "expected e.g. /twomass/measurement)") from None
        return full

    def _log_time(self, msgtype: str) -> Callable[[bytes, int], int]:
        """Log time of a message (its bytes, the time it was received or 0): the wall clock
        at receipt, or on sim time its stamp (else the last one)."""
        if not self._sim_time:
            return lambda raw, received: received or time.time_ns()
        if msgtype not in _STAMP_FIRST:
            return lambda raw, received: self._stamp_ns

        def stamp(raw: bytes, received: int) -> int:
            sec, nsec = _STAMP.unpack_from(raw, 4)  # after the 4-byte CDR header
            self._stamp_ns = max(self._stamp_ns, sec * 1_000_000_000 + nsec)
            return self._stamp_ns
        return stamp

    def _discover(self) -> None:
        """Subscribe to topics that appeared since the last look."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs:
                continue
            if self.wanted and topic not in self.wanted \
                    and not topic.startswith(self.prefixes or ("\0",)):
                continue
            if not self.wanted and topic in _SKIPPED:
                continue
            self._subscribe(topic, types[0])

    def _subscribe(self, topic: str, msgtype: str) -> None:
        pubs = self.get_publishers_info_by_topic(topic)
        if not pubs:
            return  # only subscribers so far: QoS unknown, look again later
        if not self.bag.can_record(msgtype):
            if topic not in self._warned:
                self._warned.add(topic)
                self.get_logger().warning(f"skipping {topic}: type {msgtype} unknown")
            return
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            if topic not in self._warned:
                self._warned.add(topic)
                self.get_logger().warning(f"skipping {topic}: no Python type {msgtype}")
            return
        self.bag.add(topic, msgtype, qos=[_offered_qos(p) for p in pubs],
                     type_hash=_type_hash(pubs[0]))
        write, now = self.bag.write, self._log_time(msgtype)

        def on_message(raw: bytes, received: int = 0) -> None:
            write(topic, now(raw, received), raw)

        if topic == topics.MEASUREMENT and self._progress is not None:
            progress, written = self._progress, [0]

            def on_measurement(raw: bytes, received: int = 0) -> None:
                write(topic, now(raw, received), raw)
                # Lockstep: the plant waits for this (plant.recorder_window).
                written[0] += 1
                if written[0] % PROGRESS_EVERY == 0:
                    progress.publish(clock_bytes(stamp_ns(raw)))
            on_message = on_measurement

        if topic == topics.DIAGNOSTICS and not self._sim_time:
            def on_diagnostics(raw: bytes, received: int = 0) -> None:
                write(topic, now(raw, received), raw)
                self._note_published(raw)
            on_message = on_diagnostics

        if topic == topics.RUN_INFO and self.run_id:
            def on_run_info(raw: bytes, received: int = 0) -> None:
                other = _run_id_of(raw)
                if other != self.run_id:
                    # Samples of two runs in one bag could not be told apart: stop here.
                    self.failure = (f"a second run (run_id {other or '?'}) publishes "
                                    f"{topics.RUN_INFO} on this domain; expected only run "
                                    f"{self.run_id}: two graphs on one ROS_DOMAIN_ID")
                    return
                write(topic, now(raw, received), raw)
            on_message = on_run_info

        qos = _subscription_qos(pubs)
        if self._taker is not None:
            self._subs[topic] = self._taker.add(
                topic, dataplane.type_support(cls),
                qos.reliability == ReliabilityPolicy.RELIABLE,
                qos.durability == DurabilityPolicy.TRANSIENT_LOCAL, qos.depth)
            self._handlers.append(on_message)
        else:
            self._subs[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
        print(f"recording {topic} ({msgtype})", flush=True)

    def _take(self) -> None:
        """Write what the compiled subscriptions hold, in the order it was received."""
        assert self._taker is not None
        batch = self._taker.take(_MOST)
        if len(batch) > 1:
            batch.sort(key=_received)
        handlers = self._handlers
        for index, raw, received in batch:
            handlers[index](raw, received)

    def destroy_node(self) -> None:
        """Close the compiled subscriptions first: they live on this node's rcl node."""
        if self._taker is not None:
            self._taker.close()
        super().destroy_node()

    def _note_published(self, raw: bytes) -> None:
        """Real time: the sample counts the nodes report publishing (``published TOPIC``)."""
        if self._counts_frozen:
            return
        try:
            msg = deserialize_message(raw, DiagnosticArray)
        except Exception:  # a foreign node's malformed message: not ours to judge
            return
        for st in msg.status:
            for kv in st.values:
                if kv.key.startswith(PUBLISHED) and kv.value.isdigit():
                    t = kv.key[len(PUBLISHED):]
                    n = int(kv.value)
                    if t not in self._published_base:
                        have = self.bag.counts.get(t, 0)
                        if self.run_id:
                            self._published_base[t] = (0, 0)
                        elif have:  # joined: count from a sample the bag holds
                            self._published_base[t] = (n, have)
                        else:  # not subscribed yet: what it publishes now is not owed
                            continue
                    self.published[t] = max(self.published.get(t, 0), n)

    def missed(self) -> dict[str, int]:
        """Samples published on a recorded topic that never reached the bag, per topic."""
        counts = self.bag.counts
        owed = {t: (n - self._published_base[t][0])
                - (counts.get(t, 0) - self._published_base[t][1])
                for t, n in sorted(self.published.items()) if t in self._subs}
        return {t: n for t, n in owed.items() if n > 0}


def _received(item: tuple[int, bytes, int]) -> int:
    return item[2]


def _run_id_of(raw: bytes) -> str:
    """``run_id`` of a raw std_msgs/String run record (JSON), or '' if it has none."""
    try:
        (n,) = struct.unpack_from("<I", raw, 4)
        info = json.loads(raw[8:8 + n - 1].decode())
        return str(info.get("run_id", "")) if isinstance(info, dict) else ""
    except (struct.error, UnicodeDecodeError, ValueError):
        return ""


def _report(bag: BagRecorder) -> None:
    """The message count per topic, one line each, then the total."""
    for topic in sorted(bag.counts):
        print(f"  {topic}: {bag.counts[topic]}")
    print(f"{bag.path}: {sum(bag.counts.values())} messages on {len(bag.counts)} topics",
          flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; bad parameters or a failed disk exit with 2."""
    return run_nodes([RecorderNode], lambda nodes, executor: nodes[0].spin(executor),
                     prog="twomass", args=argv)


if __name__ == "__main__":
    sys.exit(main())
