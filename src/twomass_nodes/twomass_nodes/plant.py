"""``twomass-plant``: the drive, its load machine and encoders as a ROS 2 node.

Lockstep (default): the plant owns simulated time. It publishes
/twomass/measurement(k), /clock(t_k) and /twomass/state(k), and advances to t_k+1 only once the
controller's /twomass/command stamped t_k has arrived, so a run is deterministic and
equals ``twomass simulate`` sample for sample. ``rate`` paces it to a real-time factor
(0: as fast as the graph allows). Real-time: it advances every Ts of wall-clock time
with the newest command it has (zero-order hold), like the rig's converter.

Command watchdog (real time, like a drive's command timeout,
``twomass_plant.watchdog.CommandWatchdog``): once commands have arrived,
``command_timeout`` plant periods in a row without a fresh one (a command whose
measurement is at most that many samples old) trip it: the torque reference ramps
linearly from its held value to zero over ``RAMP_SAMPLES`` samples and stays there; the
first fresh command resumes normal operation. Both are said on /twomass/events and
/diagnostics. In lockstep the plant waits instead (determinism) and ends the run after
``timeout`` s, naming what is missing.

The run begins when the parameter ``running`` becomes true (the launcher sets it once
the graph is connected); after the scenario's last sample the node exits 0, unless
``keep_running`` holds the last reference and load and carries on.
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from twomass_bags.codec import JointStateCodec
from twomass_common import scenarios, topics
from twomass_nodes.events import OK, WARN, EventPublisher
from twomass_nodes.executor import run_node
from twomass_nodes.join import SampleJoin, Values
from twomass_nodes.params import ConfigParameters, declare_value
from twomass_nodes.qos import CLOCK_QOS, EVENTS_QOS
from twomass_nodes.sample_node import SampleNode
from twomass_nodes.wire import JointStateReader, clock_bytes, stamp_ns
from twomass_plant.params import PRESETS, preset
from twomass_plant.plant import Plant
from twomass_plant.watchdog import RAMP_SAMPLES, CommandWatchdog, WatchdogEvent

__all__ = ["PlantNode", "main"]

ALONE_CHECK_PERIOD = 0.5  # s of wall-clock time between two looks for a second graph
RECORDER_POLL = 0.001  # s between two looks at a recorder the plant waits for


class PlantNode(SampleNode):
    """Plant + load machine playing the scenario's mL; publishes what the sensors see."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare the parameters, build the plant, wire the topics."""
        super().__init__("plant", **kwargs)  # kwargs: rclpy Node options (twomass-nodes)
        scen = scenarios.load(declare_value(
            self, "scenario", "closed_loop", "built-in scenario or scenario YAML file whose "
            "load torque mL the load machine plays", read_only=True))
        name = declare_value(self, "preset", "rig", "plant preset the parameters start "
                             "from", choices=tuple(PRESETS), read_only=True)
        self.params = ConfigParameters(self, preset(name), "plant", read_only=True)
        p = self.params.cfg
        self.set_period(p.Ts)
        _, self.mLa, self.mLp = scen.samples(p.Ts)  # p.u. per sample
        self.n = self.mLa.size
        self.rate: float = declare_value(
            self, "rate", 0.0, "lockstep real-time factor: 1 runs at wall-clock speed, "
            "0 as fast as the graph allows", lo=0.0)
        self.keep_running: bool = declare_value(
            self, "keep_running", False, "after the scenario's end, hold its last values "
            "and carry on instead of exiting", read_only=True)
        self.timeout: float = declare_value(
            self, "timeout", 10.0, "lockstep: end with an error when the command of a "
            "sample has not arrived within this time", unit="s", lo=0.001)
        command_timeout: int = declare_value(
            self, "command_timeout", 10, "real-time command watchdog: after this many plant "
            "periods without a fresh torque command, ramp the torque reference to zero "
            f"over {RAMP_SAMPLES} samples until commands return (0: off)", unit="samples",
            lo=0)
        self.recorder_window: int = declare_value(
            self, "recorder_window", 0, "lockstep: publish sample k only once the recorder "
            "has written sample k - window (0: no recorder to wait for)", unit="samples",
            lo=0, read_only=True)
        self._start = bool(declare_value(
            self, "running", False, "set true to start the run (the launcher does so once "
            "every node is connected)"))
        self.add_on_set_parameters_callback(self._on_set)

        self.plant = Plant(p)
        # Load the C kernel now, not in the first real-time period.
        scratch = Plant(p)
        scratch.outputs()
        scratch.advance(0.0)
        self.k = 0  # current sample
        self.me_ref = 0.0  # p.u., newest command (held in real-time mode)
        self._pending: float | None = None  # lockstep: command of sample k, not yet applied
        self._t_held = 0.0  # when the pending command was held back
        self._started = False
        self._next_alone_check = 0.0
        self._t_wall0 = 0.0
        self._t_sent = 0.0
        self._meas_codec = JointStateCodec(topics.MEASUREMENT_NAMES)
        self._state_codec = JointStateCodec(topics.STATE_NAMES)
        self._cmd = JointStateReader(("me_ref",), topics.COMMAND)
        self.join = SampleJoin(self._on_sample_command, Ts_ns=self.Ts_ns,
                               realtime=self.realtime)
        self.join.add("me_ref")
        self.join.paused = True  # until the run starts
        self._clock_pub = None if self.realtime else self.create_publisher(Clock, topics.CLOCK,
                                                                        CLOCK_QOS)
        # Latched: the launcher takes the run's wall-clock time from it after the exit.
        self._run_end = self.create_publisher(String, topics.RUN_END, EVENTS_QOS)
        self._meas = self.sample_publisher(topics.MEASUREMENT)
        self._state = self.sample_publisher(topics.STATE)
        self.raw_subscription(topics.COMMAND, self._on_command)
        self._recorded_ns = -1  # lockstep: newest measurement stamp the recorder wrote
        if self.recorder_window and not self.realtime:
            self.create_subscription(Clock, topics.RECORDED, self._on_recorded, CLOCK_QOS,
                                     raw=True)
        # The command watchdog (real time): arrivals counted in the callback, judged per step.
        self._arrivals = 0
        self._judged = 0
        self.watchdog = CommandWatchdog(command_timeout)  # it holds the timeout from now on
        # Real time only: in lockstep the plant waits for its command instead.
        self._events = EventPublisher(self, self._diag) if self.realtime else None

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        """Start on ``running: true``; re-anchor the pacing when ``rate`` changes; a new
        ``command_timeout`` applies from the next step."""
        for prm in params:
            if prm.name == "running" and prm.value:
                self._start = True
            elif prm.name == "command_timeout" and isinstance(prm.value, int) \
                    and prm.value >= 0:
                self.watchdog.set_timeout(prm.value)
            elif prm.name == "rate" and isinstance(prm.value, (int, float)) \
                    and math.isfinite(prm.value) and prm.value >= 0:
                self.rate = float(prm.value)
                if self.rate > 0:
                    self._t_wall0 = time.perf_counter() - self.k * self.Ts / self.rate
        return SetParametersResult(successful=True)

    def _load(self, k: int) -> tuple[float, float]:
        """mL_active, mL_passive at sample k [p.u.]; the last value holds past the end."""
        i = min(k, self.n - 1)
        return float(self.mLa[i]), float(self.mLp[i])

    def _publish_sample(self) -> None:
        """Sample the sensors at t_k and publish clock, measurement and true state."""
        mLa, mLp = self._load(self.k)
        m = self.plant.outputs(mLa, mLp)
        st = self.plant.state
        if not all(math.isfinite(v) for v in (*m, *st)):
            self.finish(1, f"plant state is not finite at t = {self.k * self.Ts:.4f} s")
            return
        t_ns = self.k * self.Ts_ns
        # Measurement first: the estimators on its path have the most work to do.
        self._meas.publish(self._meas_codec.encode_one(t_ns, m))  # type: ignore[arg-type]
        if self._clock_pub is not None:
            self._clock_pub.publish(clock_bytes(t_ns))  # type: ignore[arg-type]
        self._state.publish(self._state_codec.encode_one(  # type: ignore[arg-type]
            t_ns, tuple(float(v) for v in st)))
        self._t_sent = time.monotonic()
        self.watchdog.published(t_ns)

    def _advance(self, me_ref: float, periods: int = 1) -> None:
        """Apply me_ref over ``periods`` periods, then publish the sample reached.

        The sensors sample every period, also those the loop came too late for: the
        encoder speed of the sample published is then the mean over its own period (a
        count difference over one Ts), not over the whole gap.
        """
        for i in range(periods):
            mLa, mLp = self._load(self.k)
            if i:
                self.plant.outputs(mLa, mLp)  # a sample nobody receives
            self.plant.advance(me_ref, mLa, mLp)
            self.k += 1
            if self.k >= self.n and not self.keep_running:
                wall = time.perf_counter() - self._t_wall0
                self._run_end.publish(String(data=json.dumps(
                    {"samples": self.n, "simulated": self.n * self.Ts, "wall": wall,
                     "watchdog_trips": self.watchdog.trips})))
                self.finish(0, f"run complete: {self.n} samples, {self.n * self.Ts:.3f} s "
                            f"simulated in {wall:.3f} s "
                            f"({self.n * self.Ts / max(wall, 1e-9):.2f}x real time)")
                return
        self._publish_sample()

    def _on_command(self, raw: bytes) -> None:
        """The controller's me_ref; the join keeps the one for the current sample."""
        t_ns, v = self._cmd.read(raw)
        self._arrivals += 1
        self.join.offer("me_ref", t_ns, v)

    def _on_recorded(self, raw: bytes) -> None:
        """The recorder's progress: the stamp of the newest measurement it wrote."""
        self._recorded_ns = max(self._recorded_ns, stamp_ns(raw))

    def _recorder_behind(self) -> bool:
        """Lockstep: sample k + 1 would run more than the window ahead of the recorder."""
        return bool(self.recorder_window) and \
            (self.k + 1) * self.Ts_ns - self._recorded_ns > self.recorder_window * self.Ts_ns

    def _on_sample_command(self, t_ns: int, v: dict[str, Values]) -> bool:
        """Lockstep: command(k) is here; apply it now, or when the pacing says so."""
        (me_ref,) = v["me_ref"]
        if not math.isfinite(me_ref):
            self.finish(1, f"command at t = {t_ns / 1e9:.4f} s is not finite")
            return False
        due = self._t_wall0 + (self.k + 1) * self.Ts / self.rate if self.rate > 0 else 0.0
        if due > time.perf_counter() or self._recorder_behind():
            self._pending = me_ref
            self.wake_at = due
            self._t_held = time.monotonic()
        else:
            self._advance(me_ref)
        return self.exit_code is None

    def _alone(self) -> bool:
        """One plant and one controller on the domain; else end the run, saying why.

        A second publisher of the measurement (another graph's plant) or of the command
        (a second controller) would mix two runs' samples without an error anywhere.
        """
        now = time.monotonic()
        if now < self._next_alone_check:
            return True
        self._next_alone_check = now + ALONE_CHECK_PERIOD
        for topic, who in ((topics.MEASUREMENT, "plants"), (topics.COMMAND, "controllers")):
            n = self.count_publishers(topic)
            if n > 1:
                self.finish(1, f"{n} nodes publish {topic} ({who}): another graph runs on "
                            "this ROS_DOMAIN_ID, or the graph has two; one run per domain")
                return False
        return True

    def poll(self) -> None:
        """Start when asked, apply a paced command when due, detect a stalled graph."""
        if not self._alone():
            return
        if self._start and not self._started:
            self._started = True
            self.join.add("me_ref")  # nothing sent before the start is ours
            self.join.paused = False
            self._t_wall0 = time.perf_counter()
            self.get_logger().info(f"run started: {self.n} samples of {self.Ts * 1e3:g} ms "
                                   f"({self.mode})")
            if self.realtime:
                self.start_realtime()
            else:
                self._publish_sample()
            return
        if not self._started or self.realtime:
            return
        if self._pending is not None and time.perf_counter() >= (self.wake_at or 0.0):
            if self._recorder_behind():
                if time.monotonic() - self._t_held > self.timeout:
                    self.finish(1, f"the recorder wrote nothing past t = "
                                f"{max(self._recorded_ns, 0) / 1e9:.4f} s within "
                                f"{self.timeout:g} s: it is stalled or gone")
                else:
                    self.wake_at = time.perf_counter() + RECORDER_POLL
                return
            me_ref, self._pending, self.wake_at = self._pending, None, None
            self._advance(me_ref)
        elif self._pending is None and time.monotonic() - self._t_sent > self.timeout:
            self.finish(1, f"no {topics.COMMAND} for t = {self.k * self.Ts:.4f} s within "
                        f"{self.timeout:g} s: {self._stall_reason()}")

    def _stall_reason(self) -> str:
        """Which input of the loop is missing, as far as the plant can see."""
        if not self.count_publishers(topics.COMMAND):
            return (f"no node publishes {topics.COMMAND} (the controller is gone or cannot "
                    "be reached)")
        if not self.count_publishers(topics.REFERENCE):
            return (f"the controller waits for {topics.REFERENCE}, which no node publishes "
                    "(the reference node is gone or cannot be reached)")
        return ("the controller is up but sent no command for this sample: it waits for "
                "its feedback (state or estimate) or is stalled")

    def on_tick(self) -> None:
        """Real-time period: advance with the newest command, publish the new sample.

        Time does not wait for a late step: the periods it missed are integrated with
        the held command too, and their samples are not measured (gaps in the stamps).
        """
        if self.k == 0 and self.plant.k == 0 and self._t_sent == 0.0:
            self._publish_sample()
            return
        cmd = self.join.newest("me_ref")
        new = None
        if cmd is not None and self._arrivals != self._judged:
            self._judged = self._arrivals
            new = (cmd[0], cmd[1][0])
        event = self.watchdog.step(new, self.skipped)
        self.me_ref = self.watchdog.me_ref
        if event is not None:
            self._watchdog_event(event)
        self._advance(self.me_ref, 1 + self.skipped)

    def _watchdog_event(self, ev: WatchdogEvent) -> None:
        """Trip or resume: log it, publish it latched on /twomass/events and /diagnostics."""
        t = self.k * self.Ts
        if ev.tripped:
            self.get_logger().warning(f"command watchdog tripped at t = {t:.4f} s: "
                                      f"{ev.reason}")
        else:
            self.get_logger().info(f"command watchdog: resumed at t = {t:.4f} s ({ev.reason})")
        if self._events is None:
            return
        state = "tripped" if ev.tripped else "resumed"
        self._events.publish_event(
            "command_timeout" if ev.tripped else "command_resumed", t,
            {"periods": ev.periods, "trips": ev.trips, "reason": ev.reason},
            level=WARN if ev.tripped else OK, message=f"command watchdog {state}: {ev.reason}",
            values={"watchdog": "tripped" if ev.tripped else "ok",
                    "watchdog_trips": str(ev.trips)})


def main() -> None:
    """Console script ``twomass-plant``."""
    sys.exit(run_node(PlantNode, prog="twomass-plant"))
