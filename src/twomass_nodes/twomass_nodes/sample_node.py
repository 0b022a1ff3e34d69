"""Base of every sample node: lockstep or real-time stepping, diagnostics, exit code.

Lockstep (default): a node reacts to the messages of sample k and nothing else; the
plant alone decides when sample k+1 begins. Real-time: the node steps on its own
wall-clock schedule every Ts with the newest data it has, and reports its period
jitter and missed deadlines on /diagnostics once a second.
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription
from rclpy.time import Time
from sensor_msgs.msg import JointState

from twomass_common.environment import ENV_CPUS, ENV_PRIORITY
from twomass_common.topics import DIAGNOSTICS
from twomass_nodes.executor import IDLE_TIMEOUT
from twomass_nodes.params import declare_value
from twomass_nodes.qos import DIAGNOSTICS_QOS, LIVE_QOS, SAMPLE_QOS
from twomass_nodes.simtime import drop_clock_subscription
from twomass_nodes.timing import PeriodMonitor, PeriodSummary

__all__ = ["DIAGNOSTICS", "MODES", "SampleNode", "realtime_setup", "spin_together",
           "summary_values"]

MODES = ("lockstep", "realtime")
DIAG_PERIOD = 1.0  # s of wall-clock time between two reports
ENV_GC = "TWOMASS_GC"  # real time: "idle" (default) collects between periods, "auto" as usual
# Real time: the collector runs only in idle time, when at least this much is left
# before the next period (a young collection takes some tens of us here).
IDLE_GC = 0.0003  # s


def realtime_setup(environ: dict[str, str] | None = None) -> str:
    """Apply SCHED_FIFO priority and CPU pinning from the environment to every thread.

    Every thread: DDS makes its receive threads at rclpy.init, before this runs, and a
    thread keeps the scheduling it was created with. Returns what was applied ("" if
    nothing was asked); a refusal by the system is one line on stderr, and the node
    runs on with normal scheduling.
    """
    env = os.environ if environ is None else environ
    prio, cpus = env.get(ENV_PRIORITY, ""), env.get(ENV_CPUS, "")
    done: list[str] = []
    tids = [int(t) for t in os.listdir("/proc/self/task")] if (prio or cpus) else []
    prog = os.path.basename(sys.argv[0]) or "twomass-node"
    if cpus:
        try:
            want = {int(c) for c in cpus.split(",")}
            for tid in tids:
                with contextlib.suppress(ProcessLookupError):  # a thread that just ended
                    os.sched_setaffinity(tid, want)
            done.append(f"CPU {cpus}")
        except (OSError, ValueError) as exc:
            print(f"{prog}: CPU pinning {cpus} not applied ({exc}); running unpinned",
                  file=sys.stderr, flush=True)
    if prio:
        try:
            param = os.sched_param(int(prio))
            for tid in tids:
                with contextlib.suppress(ProcessLookupError):
                    os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            done.append(f"SCHED_FIFO {prio}")
        except (OSError, ValueError) as exc:
            print(f"{prog}: real-time priority {prio} not applied ({exc}); running with "
                  "normal scheduling", file=sys.stderr, flush=True)
    return ", ".join(done)


def _idle_collect() -> bool:
    """A collection of the generations due, as the automatic collector would pick them."""
    count, limit = gc.get_count(), gc.get_threshold()
    if count[0] < limit[0]:
        return False
    gen = 2 if count[2] >= limit[2] else 1 if count[1] >= limit[1] else 0
    gc.collect(gen)
    return True


def summary_values(s: PeriodSummary, Ts: float) -> list[KeyValue]:
    """The key/value pairs a node reports of its stepping (times in microseconds)."""
    return [KeyValue(key=k, value=v) for k, v in (
        ("Ts_us", f"{Ts * 1e6:.1f}"), ("ticks", str(s.ticks)), ("missed", str(s.missed)),
        ("missed_share", f"{s.missed_share:.6f}"),
        ("jitter_p50_us", f"{s.jitter_p50 * 1e6:.1f}"),
        ("jitter_p99_us", f"{s.jitter_p99 * 1e6:.1f}"),
        ("jitter_max_us", f"{s.jitter_max * 1e6:.1f}"),
        ("period_mean_us", f"{s.period_mean * 1e6:.2f}"))]


# Diagnostics key prefix of a sample topic's published count (real time).
PUBLISHED = "published "


class CountedPublisher:
    """A sample publisher that counts its messages (real time; see ``sample_publisher``)."""

    __slots__ = ("_publish", "count", "pub", "topic")

    def __init__(self, pub: Publisher, topic: str) -> None:
        """Wrap ``pub`` of ``topic``."""
        self.pub, self.topic, self.count = pub, topic, 0
        self._publish = pub.publish

    def publish(self, msg: Any) -> None:
        """Publish ``msg`` and count it."""
        self._publish(msg)
        self.count += 1

    def __getattr__(self, name: str) -> Any:
        return getattr(self.pub, name)


class SampleNode(Node):
    """A node of the graph; subclasses wire topics and implement ``on_tick``/``poll``."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        """Declare ``mode``; the subclass calls ``set_period`` once it knows Ts."""
        super().__init__(name, **kwargs)
        self.mode: str = declare_value(
            self, "mode", "lockstep", "lockstep: step when sample k's inputs arrived; "
            "realtime: step on wall-clock timers with the newest data", choices=MODES,
            read_only=True)
        self.realtime = self.mode == "realtime"
        self.exit_code: int | None = None
        self.wake_at: float | None = None  # perf_counter time a lockstep poll is due
        self.Ts = 0.001
        self.Ts_ns = 1_000_000
        self.monitor: PeriodMonitor | None = None
        self._counted: list[CountedPublisher] = []  # real time: the sample publishers
        self._rt_t0: float | None = None
        self._rt_k = 0
        self.skipped = 0  # periods the current real-time step came too late for
        self._next_diag = 0.0
        self._diag: Publisher | None = None
        self._sample_clock: Any = None
        self._sim_ns = -1

    def set_period(self, Ts: float) -> None:
        """Fix the sampling period [s]; in real-time mode also the period monitor."""
        self.Ts = Ts
        self.Ts_ns = int(round(Ts * 1e9))
        if self.realtime:
            self.monitor = PeriodMonitor(Ts)
            self._diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
            # The first publish of a type sets up its conversion: not in a period.
            self.publish_diagnostics()

    def follow_sample_time(self) -> None:
        """With use_sim_time in lockstep, take sim time from the samples this node receives.

        Every sample's stamp is t_k, exactly what /clock says during sample k, so the
        node's clock reads the same; dropping rclpy's own /clock subscription saves one
        delivery per node and sample, which on this machine costs about 0.1 ms of CPU.
        """
        if self.realtime or not self.get_parameter("use_sim_time").value:
            return
        drop_clock_subscription(self)
        self._sample_clock = self.get_clock()

    def sample_time(self, t_ns: int) -> None:
        """The newest sample time seen [ns]: the node's sim time (see follow_sample_time)."""
        if self._sample_clock is not None and t_ns > self._sim_ns:
            self._sim_ns = t_ns
            self._sample_clock.set_ros_time_override(
                Time(nanoseconds=t_ns, clock_type=ClockType.ROS_TIME))

    def sample_publisher(self, topic: str) -> Publisher:
        """Publisher of a sample topic (JointState, published as raw bytes).

        In real time it counts what it publishes: the node's diagnostics report the count
        (``published TOPIC``), so the recorder can tell samples it never received.
        """
        pub = self.create_publisher(JointState, topic, SAMPLE_QOS)
        if not self.realtime:
            return pub
        counted = CountedPublisher(pub, topic)
        self._counted.append(counted)
        return cast(Publisher, counted)

    def raw_subscription(self, topic: str, callback: Callable[[bytes], None],
                         msg_type: Any = JointState, *, history: bool = True) -> Subscription:
        """Subscription of a sample topic that hands the callback the CDR bytes.

        ``history=False``: only samples published from now on (a node joining a running
        graph: the history a writer hands a late reader may have gaps where its
        keep-last window moved on during the hand-over).
        """
        qos = SAMPLE_QOS if history else LIVE_QOS
        return self.create_subscription(msg_type, topic, callback, qos, raw=True)

    # -- stepping ---------------------------------------------------------------------

    def start_realtime(self) -> None:
        """Begin stepping every Ts from now on (real-time mode)."""
        if self._rt_t0 is None:
            self._rt_t0 = time.perf_counter()
            self._rt_k = 0
            self._next_diag = self._rt_t0 + DIAG_PERIOD

    def on_tick(self) -> None:
        """One real-time period's work (real-time mode)."""

    def poll(self) -> None:
        """Work outside callbacks, after every spin (both modes)."""

    def finish(self, code: int, message: str = "") -> None:
        """End the node's loop with exit code ``code`` (non-zero: ``message`` is an error)."""
        if message:
            (self.get_logger().error if code else self.get_logger().info)(message)
        if self.realtime:
            self.publish_diagnostics()
        self.exit_code = code

    def request_stop(self) -> None:
        """End the loop with exit code 0 at the next spin (SIGINT, SIGTERM)."""
        if self.exit_code is None:
            self.exit_code = 0

    def flush(self, timeout: float) -> None:
        """Wait until every subscriber acknowledged this node's samples (at most ``timeout``)."""
        end = time.monotonic() + timeout
        for pub in list(self.publishers):
            left = end - time.monotonic()
            if left <= 0:
                break
            with contextlib.suppress(Exception):  # a publisher being torn down
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))

    def period_summary(self) -> PeriodSummary | None:
        """Period statistics so far (real-time mode), else None."""
        return self.monitor.summary() if self.monitor is not None else None

    def publish_diagnostics(self) -> None:
        """Report period jitter and missed deadlines on /diagnostics."""
        s = self.period_summary()
        if s is None or self._diag is None:
            return
        level = DiagnosticStatus.OK if s.missed == 0 else DiagnosticStatus.WARN
        status = DiagnosticStatus(
            level=level, name=self.get_fully_qualified_name(), hardware_id="twomass",
            message=f"p99 jitter {s.jitter_p99 * 1e6:.0f} us, {s.missed} missed of "
            f"{s.ticks + s.missed} deadlines", values=summary_values(s, self.Ts) + [
                KeyValue(key=PUBLISHED + c.topic, value=str(c.count)) for c in self._counted])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag.publish(msg)

    def due_work(self, now: float) -> float:
        """Do the work due at ``now`` outside callbacks; returns how long spin_once may block.

        0.0 means work was done (a real-time period or a due lockstep poll) and the loop
        should check again at once, without spinning.
        """
        if self._rt_t0 is not None:
            due = self._rt_t0 + self._rt_k * self.Ts
            if now >= due:
                # Whole periods that passed before this step could run are missed.
                skipped = int((now - due) / self.Ts)
                self._rt_k += 1 + skipped
                self.skipped = skipped
                if self.monitor is not None:
                    self.monitor.tick(now, skipped)
                self.on_tick()
                if now >= self._next_diag:
                    self._next_diag = now + DIAG_PERIOD
                    self.publish_diagnostics()
                return 0.0
            return min(due - now, IDLE_TIMEOUT)
        if self.wake_at is not None:
            if now >= self.wake_at:
                # Due already: a spin_once with a zero timeout still costs ~0.2 ms.
                self.poll()
                return 0.0
            return min(self.wake_at - now, IDLE_TIMEOUT)
        return IDLE_TIMEOUT

    def spin(self, executor: Executor) -> int:
        """Spin until ``finish``; in real-time mode step on the wall-clock schedule."""
        return spin_together([self], executor)


def spin_together(nodes: Sequence[SampleNode], executor: Executor) -> int:
    """Spin several nodes on one executor until one of them finishes; its exit code.

    The nodes share one loop (``twomass-nodes``): each does its due work, then one
    ``spin_once`` serves the callbacks of all of them, with the shortest timeout any
    of them needs. With one node this is exactly that node's own loop. The first
    non-zero exit code wins, else 0.
    """
    # A full collection scans every object of rclpy, numpy and scipy (~25 ms here,
    # far more on a busy machine): freeze what exists so the run's collections
    # only look at what the run allocates.
    gc.collect()
    gc.freeze()
    applied = realtime_setup()
    if applied:
        nodes[0].get_logger().info(f"scheduling: {applied}")
    # Real time: no collection inside a period; the loop collects in idle time instead.
    realtime = any(n.realtime for n in nodes) and os.environ.get(ENV_GC, "idle") != "auto"
    if realtime:
        gc.disable()
    while all(n.exit_code is None for n in nodes):
        now = time.perf_counter()
        timeout = min(n.due_work(now) for n in nodes)
        if timeout <= 0.0:
            continue
        if realtime and timeout >= IDLE_GC and _idle_collect():
            continue  # the collection took part of the idle time: look at the clock again
        executor.spin_once(timeout_sec=timeout)
        for n in nodes:
            n.poll()
    for n in nodes:
        if n.realtime:
            n.publish_diagnostics()  # the final counts, also after a SIGINT
    codes = [n.exit_code for n in nodes if n.exit_code is not None]
    return next((c for c in codes if c != 0), 0)
