"""``twomass bag play``: publish a bag's messages with their original timing, CDR unchanged.

Timing: a message logged at bag time t goes out at wall time
``wall0 + (t - t_start) / rate``; a pause shifts ``wall0`` by its length. With
``clock`` the player publishes ``/clock`` = bag time before each new time stamp
(the recorded ``/clock`` is then left out), so nodes on sim time run on bag time.
Pause and resume: service ``~/pause`` (std_srvs/SetBool) or the space key on a TTY.

Controls while playing, as parameters of the player node (so any ROS tool, and the
Foxglove timeline through ``twomass view``, can set them; each is checked): ``rate``
(speed factor), ``paused`` and ``seek_to`` (a log time in ns within the bag: playback
goes on from the first message at or after it). The player says where it is on
``~/state`` (std_msgs/String, JSON ``{"t", "status", "rate", "start", "end"}``, latched)
every 0.1 s and on each change. ``hold_at_end``: at the end it waits, paused, for a
seek or Ctrl-C instead of ending (``bag play --view``, so the timeline can go back).
Messages go out as they are in the bag, byte for byte, whatever the speed.
"""

from __future__ import annotations

import functools
import select
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection, QosDurability, QosReliability

from twomass_bags.bagio import open_reader
from twomass_common import topics as contract
from twomass_common.errors import BagError

__all__ = ["PlayOptions", "Player", "play"]

_DEPTH = 1000  # per-publisher history: a slow subscriber must not lose messages
_SLEPT = 0.001  # s at the end of a wait spent in time.sleep, for a punctual publish
_STATE_PERIOD = 0.1  # s between two ~/state messages (and at least two looks at controls)


MIN_RATE, MAX_RATE = 1e-3, 1e6  # speed factors of a play
MAX_SECONDS = 1e9  # s, about 30 years: any offset into or wait for a bag

@dataclass
class PlayOptions:
    """What ``twomass bag play`` takes."""

    rate: float = 1.0  # playback speed factor (2 = twice as fast)
    start_offset: float = 0.0  # s of bag time skipped at the start
    topics: Sequence[str] = ()  # empty = every topic
    loop: bool = False
    clock: bool = False  # publish /clock from bag time
    wait: float = 0.0  # s to wait for every topic to have a subscriber first
    paused: bool = False  # start paused
    keys: bool = True  # space toggles pause when stdin is a TTY
    hold_at_end: bool = False  # wait at the end for a seek (or Ctrl-C) instead of ending

    def validate(self) -> None:
        """Reject a rate or offset that cannot be played."""
        # Bounded so that bag time over the rate and the offset in ns stay representable.
        if not MIN_RATE <= self.rate <= MAX_RATE:
            raise BagError(f"rate {self.rate:g}: expected a factor from {MIN_RATE:g} to "
                           f"{MAX_RATE:g} (1 = real time)")
        if not 0 <= self.start_offset <= MAX_SECONDS:
            raise BagError(f"start offset {self.start_offset:g} s: expected from 0 to "
                           f"{MAX_SECONDS:g} s")
        if not 0 <= self.wait <= MAX_SECONDS:
            raise BagError(f"wait {self.wait:g} s: expected from 0 to {MAX_SECONDS:g} s")


@dataclass
class PlayStats:
    """What a play published."""

    counts: dict[str, int] = field(default_factory=dict)
    loops: int = 0
    wall_s: float = 0.0
    bag_s: float = 0.0
    late_max_s: float = 0.0  # worst lag behind the schedule (s)


def select_connections(reader: Any, path: Path, names: Sequence[str],
                       skip_clock: bool) -> list[Connection]:
    """The bag's connections for ``names`` (all when empty); a missing one is a BagError."""
    have = {c.topic for c in reader.connections}
    missing = [n for n in names if n not in have]
    if missing:
        raise BagError(f"bag '{path}': missing topic {', '.join(missing)} (has: "
                       f"{', '.join(sorted(have)) or 'none'})")
    conns = [c for c in reader.connections if not names or c.topic in names]
    if skip_clock:
        conns = [c for c in conns if c.topic != contract.CLOCK]
    return conns


class Player:
    """Publishes a bag through an rclpy node; ``run()`` plays it once or in a loop."""

    def __init__(self, node: Any, executor: Any, path: str | Path, opts: PlayOptions) -> None:
        """Open the bag and create one publisher per played topic."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String
        from std_srvs.srv import SetBool

        from twomass_nodes.executor import spin_until
        from twomass_nodes.qos import LATCHED_QOS
        from twomass_nodes.recorder import message_class

        opts.validate()
        self.node, self.executor, self.opts = node, executor, opts
        self._spin_until = spin_until
        self.path = Path(path)
        self.reader = open_reader(self.path)
        self.conns = select_connections(self.reader, self.path, opts.topics, opts.clock)
        self.pubs: dict[int, Any] = {}
        by_topic: dict[str, Any] = {}
        for c in self.conns:
            if c.topic not in by_topic:
                offered = list(getattr(c.ext, "offered_qos_profiles", []) or [])
                reliable = not offered or offered[0].reliability != QosReliability.BEST_EFFORT
                # The contract's sample topics are transient local; a bag without QoS
                # (the simulator's) gets that too, which any subscriber can match.
                latched = not offered or offered[0].durability != QosDurability.VOLATILE
                qos = QoSProfile(
                    history=HistoryPolicy.KEEP_LAST, depth=_DEPTH,
                    reliability=(ReliabilityPolicy.RELIABLE if reliable
                                 else ReliabilityPolicy.BEST_EFFORT),
                    durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                else DurabilityPolicy.VOLATILE))
                try:
                    cls = message_class(c.msgtype)
                except (ImportError, AttributeError, ValueError):
                    raise BagError(f"topic {c.topic}: no Python message type {c.msgtype} "
                                   "to publish it with") from None
                by_topic[c.topic] = node.create_publisher(cls, c.topic, qos)
            self.pubs[c.id] = by_topic[c.topic]
        self._topic_pubs = by_topic
        self.clock_pub = node.create_publisher(Clock, contract.CLOCK, 10) if opts.clock else None
        self._clock_cls = Clock
        self._state_cls = String
        self.paused = opts.paused
        self._pause_changed = threading.Event()
        node.create_service(SetBool, "~/pause", self._on_pause)
        self.stats = PlayStats(counts={t: 0 for t in by_topic})
        self.start_ns = int(self.reader.start_time)
        self.end_ns = int(self.reader.end_time)
        self.rate = opts.rate
        self.position = self.start_ns + int(opts.start_offset * 1e9)
        self._seek: int | None = None
        self._changed = False  # a control changed while waiting: look again
        self._ended = False
        self._state_pub = node.create_publisher(String, "~/state", LATCHED_QOS)
        self._state_at = 0.0
        self._declare_controls()

    # -- pause ------------------------------------------------------------------------

    def _on_pause(self, request: Any, response: Any) -> Any:
        """SetBool: true pauses, false resumes."""
        self.set_paused(bool(request.data))
        response.success = True
        response.message = "paused" if self.paused else "playing"
        return response

    def set_paused(self, paused: bool) -> None:
        """Pause or resume playback."""
        if paused != self.paused:
            self.paused = paused
            self._changed = True
            self._pause_changed.set()
            print("paused" if paused else "playing", file=sys.stderr, flush=True)
            self._publish_state(force=True)

    # -- controls (parameters) ------------------------------------------------------------

    def _declare_controls(self) -> None:
        from rcl_interfaces.msg import ParameterDescriptor

        def doc(text: str) -> ParameterDescriptor:
            return ParameterDescriptor(description=text)

        self.node.declare_parameter("rate", float(self.rate), doc(
            f"playback speed factor, {MIN_RATE:g} to {MAX_RATE:g} (1 = real time)"))
        self.node.declare_parameter("paused", bool(self.paused), doc("playback paused"))
        self.node.declare_parameter("seek_to", -1, doc(
            "set to a log time [ns] within the bag: playback goes on from there (-1: none)"))
        self.node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params: list[Any]) -> Any:
        from rcl_interfaces.msg import SetParametersResult

        def refuse(why: str) -> Any:
            return SetParametersResult(successful=False, reason=why)

        todo: list[Callable[[], None]] = []
        for p in params:
            v = p.value
            if p.name == "rate":
                if isinstance(v, bool) or not isinstance(v, (int, float)) \
                        or not MIN_RATE <= v <= MAX_RATE:
                    return refuse(f"rate {v!r}: expected a factor from {MIN_RATE:g} to "
                                  f"{MAX_RATE:g} (1 = real time)")
                todo.append(functools.partial(self._set_rate, float(v)))
            elif p.name == "paused":
                if not isinstance(v, bool):
                    return refuse(f"paused {v!r}: expected true or false")
                todo.append(functools.partial(self.set_paused, v))
            elif p.name == "seek_to":
                if isinstance(v, bool) or not isinstance(v, int):
                    return refuse(f"seek_to {v!r}: expected a log time in ns")
                if v == -1:
                    continue
                if not self.start_ns <= v <= self.end_ns:
                    return refuse(f"seek_to {v}: expected a log time from {self.start_ns} "
                                  f"to {self.end_ns} ns (the bag's)")
                todo.append(functools.partial(self._set_seek, v))
        for do in todo:
            do()
        return SetParametersResult(successful=True)

    def _set_rate(self, rate: float) -> None:
        if rate != self.rate:
            self.rate = rate
            self._changed = True
            self._publish_state(force=True)

    def _set_seek(self, t_ns: int) -> None:
        self._seek = t_ns
        self._changed = True

    def _publish_state(self, force: bool = False) -> None:
        """``~/state``: where playback is, every _STATE_PERIOD s and on each change."""
        import json

        now = time.perf_counter()
        if not force and now - self._state_at < _STATE_PERIOD:
            return
        self._state_at = now
        status = "ended" if self._ended else "paused" if self.paused else "playing"
        msg = self._state_cls()
        msg.data = json.dumps({"t": self.position, "status": status, "rate": self.rate,
                               "start": self.start_ns, "end": self.end_ns})
        self._state_pub.publish(msg)

    def _watch_keys(self) -> None:
        """Space toggles pause (stdin in cbreak mode while playing)."""
        import termios
        import tty

        fd = sys.stdin.fileno()
        old = termios.tcgetattr(fd)
        try:
            tty.setcbreak(fd)
            while not self._done:
                ready, _, _ = select.select([fd], [], [], 0.2)
                if ready and sys.stdin.read(1) == " ":
                    self.set_paused(not self.paused)
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)

    # -- timing -----------------------------------------------------------------------

    def _spin_for(self, seconds: float) -> None:
        """Serve callbacks (pause, controls) for ``seconds`` of wall time, or until one
        of the controls changed."""
        end = time.perf_counter() + seconds
        # The last ms asleep: a spin_once ends up to about a ms later than it was asked to.
        self._spin_until(self.executor, lambda: self._changed, seconds - _SLEPT)
        if not self._changed and (left := end - time.perf_counter()) > 0:
            time.sleep(left)

    def wait_for_subscribers(self) -> None:
        """Wait up to ``opts.wait`` s until every played topic has a subscriber."""
        end = time.perf_counter() + self.opts.wait
        while time.perf_counter() < end:
            if all(p.get_subscription_count() > 0 for p in self._topic_pubs.values()):
                return
            self._changed = False  # a control set now is taken when playing starts
            self._spin_for(0.05)

    def _messages(self, start: int) -> Iterator[tuple[Connection, int, bytes]]:
        yield from self.reader.messages(connections=self.conns, start=start)

    def _play_once(self) -> None:
        """Play from the start offset to the end, following seeks."""
        start: int | None = self.start_ns + int(self.opts.start_offset * 1e9)
        if self._seek is not None:  # asked for before playing began
            start = self._seek
        while start is not None and not self._done:
            self._seek = None
            self._ended = False
            start = self._play_from(start)
            if start is None and self.opts.hold_at_end and not self._done:
                start = self._hold()

    def _hold(self) -> int | None:
        """At the end: wait for a seek (its target) or the stop (None)."""
        self._ended = True
        self._publish_state(force=True)
        while not self._done and self._seek is None:
            self._changed = False
            self._spin_for(_STATE_PERIOD)
        return self._seek

    def _play_from(self, t0: int) -> int | None:
        """Play from log time ``t0``; the target of a seek that ends it, else None."""
        # The schedule: a message logged at t goes out at wall0 + (t - t0) / rate; a
        # pause or a change of rate starts a new one from the message at hand.
        wall0, rate = time.perf_counter(), self.rate
        first = last_t = -1
        clock_msg = self._clock_cls()
        counts = self.stats.counts
        try:
            for conn, t_ns, raw in self._messages(t0):
                if first < 0:
                    first = t_ns
                while True:
                    self._changed = False
                    if self._seek is not None:
                        return self._seek
                    if self.paused:
                        self._publish_state()
                        while self.paused and not self._done and self._seek is None:
                            self._changed = False
                            self._spin_for(0.05)
                        t0, wall0 = t_ns, time.perf_counter()
                        continue
                    if self.rate != rate:
                        # The new speed counts from the last message out.
                        t0, wall0, rate = (last_t if last_t >= 0 else t_ns), \
                            time.perf_counter(), self.rate
                    left = wall0 + (t_ns - t0) / 1e9 / rate - time.perf_counter()
                    if left > 0:
                        self._spin_for(left)
                        if self._changed:  # a new rate, a pause or a seek while waiting
                            continue
                    else:
                        self.stats.late_max_s = max(self.stats.late_max_s, -left)
                        if time.perf_counter() - self._state_at >= _STATE_PERIOD:
                            # Far behind (a high rate): controls still get served.
                            self.executor.spin_once(timeout_sec=0)
                            if self._changed:
                                continue
                    break
                if self._done:
                    return None
                if self.clock_pub is not None and t_ns != last_t:
                    clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
                    self.clock_pub.publish(clock_msg)
                last_t = t_ns
                self.pubs[conn.id].publish(bytes(raw))
                counts[conn.topic] += 1
                self.position = t_ns
                self._publish_state()
            return None
        finally:
            if first >= 0:
                self.stats.bag_s += max(0, last_t - first) / 1e9

    def run(self) -> PlayStats:
        """Play (and loop) until the end of the bag or until stopped."""
        self._done = False
        keys = None
        if self.opts.keys and sys.stdin.isatty():
            keys = threading.Thread(target=self._watch_keys, daemon=True)
            keys.start()
        start = time.perf_counter()
        try:
            self.wait_for_subscribers()
            while True:
                self._play_once()
                self.stats.loops += 1
                if not self.opts.loop or self._done:
                    break
            from rclpy.duration import Duration

            for pub in self._topic_pubs.values():
                pub.wait_for_all_acked(Duration(seconds=5))  # reliable: let the last ones land
        finally:
            self._done = True
            self.stats.wall_s = time.perf_counter() - start
            self.reader.close()
        return self.stats

    def stop(self) -> None:
        """End playback at the next message."""
        self._done = True


def play(path: str | Path, opts: PlayOptions) -> PlayStats:
    """Play a bag in a node of its own until it ends, SIGINT or SIGTERM."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    rclpy.init()
    node = rclpy.create_node("twomass_player")
    executor = EventsExecutor()
    executor.add_node(node)
    player: Player | None = None
    try:
        player = Player(node, executor, path, opts)
        return player.run()
    except (KeyboardInterrupt, ExternalShutdownException):
        return player.stats if player is not None else PlayStats()
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
