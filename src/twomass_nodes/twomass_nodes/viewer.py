"""``twomass-viewer``: the running graph live in Foxglove, over the Foxglove WebSocket protocol.

Every ``/twomass/...`` topic and ``/diagnostics`` is advertised as a channel with its
ros2msg schema (the full message definition) and forwarded as the CDR bytes received,
never re-encoded. Topics that appear later (an estimator started while the graph runs)
are found again every ``discovery_period``. A topic is subscribed on the ROS side only
while a Foxglove client subscribes to its channel, and then best-effort: a reader that
acknowledges nothing cannot make a reliable writer wait. Its samples are not handed to
a callback one by one: they collect in the reader's history and are taken in batches
every ``_DRAIN`` s, all topics in one call of the compiled taker (``dataplane.Taker``,
rclpy's take per message where the extension is not built), so a sample costs the
viewer no executor wake-up and no Python call of its own to take it (docs/view.md).

Log time of a message: the ``header.stamp`` of stamped types (t_k in lockstep, so the
plots run on the rig's time), else the last stamp seen. A new run on
``/twomass/run_info`` starts a new session in the clients (time starts again at 0).

Operating (``twomass_nodes.operate``): every node's parameters, the estimator verbs as
services, the connection graph, with ``allow_publish`` a client's speed setpoint, and
with ``playback_start``/``playback_end`` (``bag play --view``) the timeline. On an
address other than loopback, control needs ``allow_control``; a token in the
environment variable TWOMASS_VIEW_TOKEN (never a ROS parameter, which any node could
read) unlocks it per client.

A hang ends the viewer: the SDK's Python binding holds the GIL while it waits for a
lock of its server, and its own threads hold that lock while they wait for the GIL to
call the listener (a client's parameter subscription crossing a parameter update was
seen to do it). Nothing in Python can run after that, so a watchdog thread that never
takes the GIL ends the process after ``HANG`` s with exit code ``HUNG_EXIT`` and one
line saying so; ``twomass launch --view`` and ``bag play --view`` start the viewer
again. The run itself never waits for the viewer.

Parameters: ``host``, ``port`` (0: any free port; the URL goes to stdout),
``discovery_period`` (s), ``allow_control``, ``allow_publish``, ``tls_cert`` and
``tls_key`` (PEM files), ``playback_start``/``playback_end`` (ns). SIGINT or SIGTERM
stops the server.
"""

from __future__ import annotations

import functools
import json
import math
import os
import struct
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import foxglove
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from twomass_bags.msgdefs import MSGDEFS
from twomass_common import topics
from twomass_common.errors import ConfigError
from twomass_nodes import dataplane, logthrottle
from twomass_nodes.executor import run_nodes, spin_until
from twomass_nodes.operate.access import Access
from twomass_nodes.operate.desk import ControlDesk
from twomass_nodes.params import declare_value, refuse_undeclared_overrides
from twomass_nodes.qos import LATCHED_QOS
from twomass_nodes.recorder import _run_id_of, message_class
from twomass_nodes.simtime import drop_clock_subscription

__all__ = ["HANG", "HUNG_EXIT", "TOKEN_ENV", "VIEW_QOS", "ViewerNode", "forwarded", "main",
           "message_definition"]

TOKEN_ENV = "TWOMASS_VIEW_TOKEN"

# Best effort: the writer neither waits for nor resends to this reader, whatever it does.
# Volatile: no history handed over on a subscribe (a viewer shows what happens now). The
# depth holds what arrives between two batches (1 s at 1 kHz); beyond it the oldest goes.
VIEW_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
_PREFIX = "/twomass/"
_OTHERS = (topics.DIAGNOSTICS,)
# Types whose CDR starts with a stamp (std_msgs/Header or builtin_interfaces/Time).
_STAMP_FIRST = frozenset({"sensor_msgs/msg/JointState", "rosgraph_msgs/msg/Clock",
                          "diagnostic_msgs/msg/DiagnosticArray"})
_STAMP = struct.Struct("<iI")
_SINK_POLL = 0.1  # s between two looks at which channels a client subscribes to
_PENDING_MAX = 100  # unstamped messages held until the first stamp
_DRAIN = 0.02  # s between two batches taken from the readers
_MOST = 100_000  # messages one batch takes at most (100 topics' full histories)
HANG = 15.0  # s without a batch taken: the viewer's Python is stuck (module docstring)
HUNG_EXIT = 3
_HUNG = (f"twomass-viewer: its loop has not run for {HANG:g} s (the Foxglove SDK holds the "
         "Python lock while it waits for one of its own; a client's parameter subscription "
         f"crossed a parameter update); it ends with exit code {HUNG_EXIT} so that it can "
         "be started again; the run is not affected")


def forwarded(topic: str) -> bool:
    """Whether the viewer forwards ``topic``: the contract's topics and /diagnostics."""
    return topic.startswith(_PREFIX) or topic in _OTHERS


@functools.cache
def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def message_definition(msgtype: str) -> str | None:
    """The full ros2msg definition of ``msgtype`` (with its dependencies), or None."""
    if msgtype in MSGDEFS:
        return MSGDEFS[msgtype][0]
    try:
        return str(_typestore().generate_msgdef(msgtype)[0])
    except (KeyError, ValueError, TypeError):
        return None


@dataclass
class _Forward:
    """One forwarded topic: its Foxglove channel and, while a client wants it, its reader."""

    topic: str
    msgtype: str
    cls: Any
    channel: foxglove.Channel
    sub: Any = None  # rclpy's reader, or the taker's index of it
    forward: Callable[[bytes], None] | None = None


class ViewerNode(Node):
    """Runs the Foxglove WebSocket server and feeds it the graph's raw messages."""

    def __init__(self, **kwargs: Any) -> None:
        """Read the parameters, start the server and start discovering topics."""
        super().__init__("twomass_viewer", **kwargs)
        host = str(declare_value(self, "host", "127.0.0.1", "address the Foxglove WebSocket "
                                 "server listens on"))
        port = int(declare_value(self, "port", 8765, "TCP port of the Foxglove WebSocket "
                                 "server (0: any free port)", lo=0, hi=65535))
        discovery = float(declare_value(self, "discovery_period", 0.5, "seconds between two "
                                        "looks for new topics", unit="s", lo=1e-3, hi=3600.0))
        allow_control = bool(declare_value(self, "allow_control", False, "on an address "
                                           "other than loopback: let clients set "
                                           "parameters, call services and publish"))
        allow_publish = bool(declare_value(self, "allow_publish", False, "let a client "
                                           "publish /twomass/reference (real time)"))
        tls = [str(declare_value(self, k, "", f"PEM file of the server's TLS {what} "
                                 "(with the other: wss:// only)"))
               for k, what in (("tls_cert", "certificate"), ("tls_key", "private key"))]
        span = [int(declare_value(self, k, -1, f"{what} of the played bag [ns] (twomass bag "
                                  "play --view: the timeline; -1: live)"))
                for k, what in (("playback_start", "start"), ("playback_end", "end"))]
        refuse_undeclared_overrides(self)
        if not host.strip():
            raise ConfigError("viewer: parameter 'host' is empty (expected an address, e.g. "
                              "127.0.0.1)")
        cert, key = (_read_pem(path, name) for path, name in zip(
            tls, ("tls_cert", "tls_key"), strict=True))
        if (cert is None) != (key is None):
            raise ConfigError("viewer: tls_cert and tls_key go together (expected both PEM "
                              "files, or neither)")
        self.access = Access(host, allow_control=allow_control,
                             token=os.environ.get(TOKEN_ENV, ""))
        # The viewer keeps no clock of its own: log times come from the messages' stamps.
        drop_clock_subscription(self)
        self._stamp_ns = 0
        self.desk = ControlDesk(self, self.access, allow_publish=allow_publish,
                                playback=(span[0], span[1]) if min(span) >= 0 else None,
                                stamp=lambda: self._stamp_ns)
        try:
            self.server = foxglove.start_server(
                name="twomass", host=host, port=port, capabilities=self.desk.capabilities,
                server_listener=self.desk.listener, supported_encodings=["json", "cdr"],
                services=self.desk.services, playback_time_range=self.desk.span,
                tls_cert=cert, tls_key=key)
        except RuntimeError as exc:
            self.desk.close()
            why = str(exc).removeprefix("FoxgloveError: ")
            raise ConfigError(f"viewer: cannot listen on {host}:{port} ({why}; expected a "
                              "free port and an address of this machine)") from None
        self.desk.server = self.server
        self.url = f"{'wss' if cert else 'ws'}://{host}:{self.server.port}"
        self._forwards: dict[str, _Forward] = {}
        self._warned: set[str] = set()
        self._pending: list[tuple[foxglove.Channel, bytes]] = []
        self._run_id: str | None = None
        self._run_info_sub: Any = None
        self._stopping = False
        # The readers of forwarded topics live on a node no executor serves: DDS keeps
        # their samples until a batch takes them (the executor would wake per sample).
        self._tap = rclpy.create_node(f"{self.get_name()}_tap", context=self.context,
                                      use_global_arguments=False, enable_rosout=False,
                                      start_parameter_services=False)
        self._taker: Any = dataplane.Taker(self._tap) if dataplane.AVAILABLE else None
        self._taken: dict[int, Callable[[bytes], None]] = {}  # taker index -> forward
        self._watchdog: Any = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(discovery, self._discover, clock=steady)
        self.create_timer(_SINK_POLL, self._follow_clients, clock=steady)
        self.create_timer(_DRAIN, self._drain, clock=steady)
        self._discover()

    def spin(self, executor: Executor) -> int:
        """Say where the server listens, then serve until SIGINT/SIGTERM."""
        print(f"twomass view: Foxglove WebSocket server on {self.url} (in Foxglove: Open "
              f"connection, Foxglove WebSocket, {self.url})", flush=True)
        notice = self.access.notice()
        if notice:
            print(f"twomass view: {notice}", file=sys.stderr, flush=True)
        if dataplane.AVAILABLE:
            self._watchdog = dataplane.Watchdog(HANG, _HUNG, HUNG_EXIT)  # petted by _drain
        spin_until(executor, lambda: self._stopping, math.inf)
        return 0

    def request_stop(self) -> None:
        """End serving soon (called from a signal handler)."""
        self._stopping = True

    def flush(self, timeout: float) -> None:
        """Nothing to wait for: the viewer publishes on the ROS side only a client's
        setpoints, each superseded by the next."""

    def close(self) -> None:
        """Stop the WebSocket server (clients see the connection close) and the workers."""
        if self._watchdog is not None:
            self._watchdog.close()  # stopping may take its while: no hang
        self.server.stop()
        self.desk.close()
        if self._taker is not None:
            self._taker.close()  # its readers live on the tap's rcl node
        self._tap.destroy_node()

    def destroy_node(self) -> None:
        """Stop the server, then release the node's entities."""
        self.close()
        super().destroy_node()

    # -- topics -----------------------------------------------------------------------

    def _discover(self) -> None:
        """Advertise new forwarded topics; follow the run's nodes and its graph."""
        self.desk.look()
        for topic, types in self.get_topic_names_and_types():
            if topic in self._forwards or not forwarded(topic) or not types:
                continue
            if not self.count_publishers(topic):
                continue  # only subscribers so far (our own among them): nothing to show
            self._advertise(topic, types[0])

    def _advertise(self, topic: str, msgtype: str) -> None:
        text = message_definition(msgtype)
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            cls = None
        if text is None or cls is None:
            if topic not in self._warned:
                self._warned.add(topic)
                self.get_logger().warning(f"not forwarding {topic}: no message definition "
                                          f"of {msgtype}")
            return
        schema = foxglove.Schema(name=msgtype, encoding="ros2msg", data=text.encode())
        channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
        self._forwards[topic] = _Forward(topic, msgtype, cls, channel)
        print(f"advertising {topic} ({msgtype})", flush=True)
        if topic == topics.RUN_INFO:
            # Always read: a new run restarts time at 0, its clients start a new session.
            # Reliable is harmless here: one latched message per run.
            self._run_info_sub = self.create_subscription(
                cls, topic, functools.partial(self._on_run_info, channel), LATCHED_QOS,
                raw=True)

    def _follow_clients(self) -> None:
        """Subscribe to a topic while a client subscribes to its channel, and only then."""
        for fw in self._forwards.values():
            if fw.topic == topics.RUN_INFO:
                continue
            wanted = fw.channel.has_sinks()
            if wanted and fw.sub is None:
                fw.forward = self._forwarder(fw)
                if self._taker is not None:
                    fw.sub = self._taker.add(fw.topic, dataplane.type_support(fw.cls),
                                             False, False, VIEW_QOS.depth)  # best effort, volatile
                    self._taken[fw.sub] = fw.forward
                else:
                    fw.sub = self._tap.create_subscription(fw.cls, fw.topic, _never,
                                                           VIEW_QOS, raw=True)
            elif not wanted and fw.sub is not None:
                if self._taker is not None:
                    self._taker.remove(fw.sub)
                    del self._taken[fw.sub]
                else:
                    self._tap.destroy_subscription(fw.sub)
                fw.sub = None

    def _drain(self) -> None:
        """Take every sample the readers hold and log it, topic by topic."""
        if self._watchdog is not None:
            self._watchdog.pet()
        if self._taker is not None:
            taken = self._taken
            for index, raw, _received in self._taker.take(_MOST):
                taken[index](raw)
            return
        for fw in self._forwards.values():
            sub, forward = fw.sub, fw.forward
            if sub is None or forward is None:
                continue
            with sub.handle:
                while (taken := sub.handle.take_message(fw.cls, True)) is not None:
                    forward(taken[0])

    # -- messages ---------------------------------------------------------------------

    def _forwarder(self, fw: _Forward) -> Callable[[bytes], None]:
        """The raw callback of one topic: its bytes to its channel, with a log time."""
        log = fw.channel.log
        if fw.msgtype in _STAMP_FIRST:
            def stamped(raw: bytes) -> None:
                sec, nsec = _STAMP.unpack_from(raw, 4)  # after the 4-byte CDR header
                t = sec * 1_000_000_000 + nsec
                self._stamp_ns = t
                if self._pending:
                    self._flush_pending(t)
                log(raw, log_time=t)
            return stamped

        def unstamped(raw: bytes) -> None:
            self._log_unstamped(fw.channel, raw)
        return unstamped

    def _log_unstamped(self, channel: foxglove.Channel, raw: bytes) -> None:
        if self._stamp_ns:
            channel.log(raw, log_time=self._stamp_ns)
        else:
            # No time yet (a run's record comes before its first sample): wait for it, so
            # that wall clock and simulated time never share one timeline.
            if len(self._pending) < _PENDING_MAX:
                self._pending.append((channel, raw))

    def _flush_pending(self, t: int) -> None:
        for channel, raw in self._pending:
            channel.log(raw, log_time=t)
        self._pending.clear()

    def _on_run_info(self, channel: foxglove.Channel, raw: bytes) -> None:
        self.desk.mode = _mode_of(raw)
        run_id = _run_id_of(raw)
        if self._run_id is not None and run_id != self._run_id:
            self.server.clear_session()
            self._stamp_ns = 0
            self._pending.clear()
        self._run_id = run_id
        if channel.has_sinks():
            self._log_unstamped(channel, raw)


def _mode_of(raw: bytes) -> str | None:
    """The run's mode from its /twomass/run_info record (CDR of a std_msgs/String)."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    try:
        rec = json.loads(deserialize_message(raw, String).data)
    except (ValueError, TypeError):
        return None
    mode = rec.get("mode") if isinstance(rec, dict) else None
    return str(mode) if mode else None


def _read_pem(path: str, name: str) -> bytes | None:
    """The bytes of a PEM file parameter; None when it is empty."""
    if not path:
        return None
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"viewer: {name} '{path}': {exc.strerror} (expected a PEM "
                          "file)") from None
    if b"-----BEGIN" not in data:
        raise ConfigError(f"viewer: {name} '{path}': not a PEM file (expected -----BEGIN "
                          "...)")
    return data


def _never(_raw: bytes) -> None:
    """Callback of the tap's readers: no executor serves them, so it never runs."""


def main(argv: Sequence[str] | None = None) -> int:
    """Serve until SIGINT/SIGTERM; bad parameters or a port in use exit with 2."""
    sdk_log = logthrottle.install()  # one bad client must not write a line per item
    try:
        return run_nodes([ViewerNode], lambda nodes, executor: nodes[0].spin(executor),
                         prog="twomass", args=argv)
    finally:
        sdk_log.close()


if __name__ == "__main__":
    sys.exit(main())
