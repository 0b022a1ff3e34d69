"""``twomass bag play``: publish a bag's messages with their original timing, CDR unchanged.

Timing: a message logged at bag time t goes out at wall time
``wall0 + (t - t_start) / rate``; a pause shifts ``wall0`` by its length. With
``clock`` the player publishes ``/clock`` = bag time before each new time stamp
(the recorded ``/clock`` is then left out), so nodes on sim time run on bag time.
Pause and resume: service ``~/pause`` (std_srvs/SetBool) or the space key on a TTY.
"""

from __future__ import annotations

import select
import sys
import threading
import time
from collections.abc import Iterator, Sequence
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
        from std_srvs.srv import SetBool

        from twomass_nodes.executor import spin_until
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
        self.paused = opts.paused
        self._pause_changed = threading.Event()
        node.create_service(SetBool, "~/pause", self._on_pause)
        self.stats = PlayStats(counts={t: 0 for t in by_topic})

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
            self._pause_changed.set()
            print("paused" if paused else "playing", file=sys.stderr, flush=True)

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
        """Serve callbacks (the pause service) for ``seconds`` of wall time."""
        end = time.perf_counter() + seconds
        # The last ms asleep: a spin_once ends up to about a ms later than it was asked to.
        self._spin_until(self.executor, lambda: False, seconds - _SLEPT)
        if (left := end - time.perf_counter()) > 0:
            time.sleep(left)

    def wait_for_subscribers(self) -> None:
        """Wait up to ``opts.wait`` s until every played topic has a subscriber."""
        end = time.perf_counter() + self.opts.wait
        while time.perf_counter() < end:
            if all(p.get_subscription_count() > 0 for p in self._topic_pubs.values()):
                return
            self._spin_for(0.05)

    def _messages(self) -> Iterator[tuple[Connection, int, bytes]]:
        start = self.reader.start_time + int(self.opts.start_offset * 1e9)
        yield from self.reader.messages(connections=self.conns, start=start)

    def _play_once(self) -> None:
        rate = self.opts.rate
        t0 = self.reader.start_time + int(self.opts.start_offset * 1e9)
        wall0 = time.perf_counter()
        last_t = -1
        clock_msg = self._clock_cls()
        counts = self.stats.counts
        for conn, t_ns, raw in self._messages():
            due = wall0 + (t_ns - t0) / 1e9 / rate
            left = due - time.perf_counter()
            if left > 0:
                self._spin_for(left)
            else:
                self.stats.late_max_s = max(self.stats.late_max_s, -left)
            if self.paused:
                paused_at = time.perf_counter()
                while self.paused and not self._done:
                    self._spin_for(0.05)
                wall0 += time.perf_counter() - paused_at
            if self._done:
                return
            if self.clock_pub is not None and t_ns != last_t:
                clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
                self.clock_pub.publish(clock_msg)
            last_t = t_ns
            self.pubs[conn.id].publish(bytes(raw))
            counts[conn.topic] += 1
        self.stats.bag_s += max(0, last_t - t0) / 1e9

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
