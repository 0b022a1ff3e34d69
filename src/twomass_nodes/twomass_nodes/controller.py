"""``twomass-controller``: the PI speed controller with k1, k2 feedbacks as a ROS 2 node.

Lockstep: for sample k it waits for reference(k), measurement(k) and the feedback of
sample k (state(k) for ``feedback: true``, estimate(k) of the chosen estimator, nothing
for ``none``), then publishes command(k) with header.frame_id = the feedback source.
Real-time: every Ts it acts on the newest of each and stamps the command with the
measurement it used.

``feedback`` may be set while running. The new source is subscribed first and the
switch happens at the first sample for which both sources have delivered (make before
break); the integrator absorbs the difference the new source makes, so me_ref does not
jump. When the source in use stops delivering for ``feedback_timeout``, the controller
falls back to ``feedback_fallback`` the same way, and says so on /diagnostics and on the
latched event topic /twomass/events. What is fed back when is decided by
``twomass_control.feedback_switch.FeedbackSwitch``; this node wires it to the topics and
parameters. Design parameters (w0, xi, ...) may be set too; they take effect at the
next sample.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription

from twomass_bags.codec import JointStateCodec
from twomass_common import scenarios, topics
from twomass_common.config import override
from twomass_common.errors import ConfigError
from twomass_common.sources import FEEDBACK_BUILTIN, NONE, TRUE, source_name_error
from twomass_control.controller import ControllerParams, SpeedController
from twomass_control.feedback_switch import (
    ASKED,
    LOCKSTEP_TIMEOUT,
    REALTIME_TIMEOUT_SAMPLES,
    FeedbackSwitch,
    Sample,
    SwitchEvent,
    effective_timeout,
)
from twomass_nodes.events import OK, WARN, EventPublisher
from twomass_nodes.executor import run_node
from twomass_nodes.join import SampleJoin, Values
from twomass_nodes.params import ConfigParameters, declare_value
from twomass_nodes.sample_node import SampleNode
from twomass_nodes.wire import JointStateReader

__all__ = ["ControllerNode", "main"]


def _topic_of(source: str) -> str:
    return topics.STATE if source == TRUE else topics.estimate_topic(source)


class ControllerNode(SampleNode):
    """Speed controller (eqs. 5-9): me_ref from w_ref, w1 and the fed-back w2, ms."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare the parameters, build the controller, wire the topics."""
        super().__init__("controller", **kwargs)  # kwargs: rclpy Node options (twomass-nodes)
        scen = scenarios.load(declare_value(
            self, "scenario", "closed_loop", "built-in scenario or scenario YAML file whose "
            "controller defaults (w0, xi) apply", read_only=True))
        base = override(ControllerParams(), dict(scen.controller), "controller")
        self.params = ConfigParameters(self, base, "controller", read_only=("Ts",))
        self.set_period(self.params.cfg.Ts)
        feedback: str = declare_value(
            self, "feedback", TRUE, "what feeds w2 and ms back: true (the plant's state), "
            "none (classical PI, k1 = k2 = 0) or an estimator name")
        fallback: str = declare_value(
            self, "feedback_fallback", NONE, "source the controller falls back to when "
            "the one in use stops delivering: true, none or an estimator name")
        timeout = float(declare_value(
            self, "feedback_timeout", 0.0, "how long the source in use may stay silent "
            f"before the fallback (0: {LOCKSTEP_TIMEOUT:g} s of wall-clock time in "
            f"lockstep, {REALTIME_TIMEOUT_SAMPLES} periods in real time)", unit="s", lo=0.0,
            hi=3600.0))
        for name, value in (("feedback", feedback), ("feedback_fallback", fallback)):
            why = source_name_error(name, value)
            if why:
                raise ConfigError(f"parameter 'controller.{why}")
        # The switch decides which source is fed back and when that changes; this node
        # wires it: subscriptions, parameters, events.
        self.switch = FeedbackSwitch(self.params.cfg, feedback, fallback,
                                     self._timeout(timeout))
        self.add_on_set_parameters_callback(self._on_set)
        # Load the kernel now, not in the first real-time period.
        SpeedController(self.params.cfg).step(0.0, 0.0, 0.0, 0.0)

        self._ref = JointStateReader(topics.REFERENCE_NAMES, topics.REFERENCE)
        self._meas = JointStateReader(("w1",), topics.MEASUREMENT)
        self._pub = self.sample_publisher(topics.COMMAND)
        self._codec = JointStateCodec(topics.COMMAND_NAMES, feedback)
        self._events = EventPublisher(self, self._diag)
        self.raw_subscription(topics.REFERENCE, self._on_reference)
        self.raw_subscription(topics.MEASUREMENT, self._on_measurement)
        self.join = SampleJoin(self._step, Ts_ns=self.Ts_ns, realtime=self.realtime)
        self._rt_used = -1  # real time: stamp of the last measurement acted on
        self.join.add("ref")
        self.join.add("w1")
        # The source in use ("fb") and, while a switch is pending, the next one ("next").
        self._subs: dict[str, Subscription] = {}
        self._readers: dict[str, JointStateReader] = {}
        self._rt_t_first = 0  # real time: stamp of the first measurement [ns]
        self._subscribe("fb", feedback)
        self.follow_sample_time()

    @property
    def feedback(self) -> str:
        """The source in use."""
        return self.switch.source

    # -- parameters -------------------------------------------------------------------

    def _timeout(self, seconds: float) -> float:
        return effective_timeout(seconds, realtime=self.realtime, Ts=self.Ts)

    def _running_estimators(self) -> list[str]:
        return sorted(n for t, _ in self.get_topic_names_and_types()
                      if (n := topics.estimator_of(t)) is not None
                      and self.count_publishers(t) > 0)

    def _publishes(self, source: str) -> bool:
        return self.count_publishers(topics.estimate_topic(source)) > 0

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        """Accept a feedback source only if it is valid and someone publishes it."""
        for prm in params:
            if prm.name == "feedback_timeout":
                if isinstance(prm.value, (int, float)) and math.isfinite(prm.value) \
                        and prm.value >= 0:
                    self.switch.timeout = self._timeout(float(prm.value))
                continue
            if prm.name not in ("feedback", "feedback_fallback"):
                continue
            why = source_name_error(prm.name, prm.value)
            if prm.name == "feedback_fallback":
                if why:
                    return SetParametersResult(successful=False, reason=why)
                self.switch.fallback = str(prm.value)
                continue
            if prm.value == self.feedback:
                if self.switch.cancel():
                    self._unsubscribe("next")  # back to the source in use: nothing to do
                continue
            if not why and prm.value not in FEEDBACK_BUILTIN:
                topic = topics.estimate_topic(prm.value)
                if self.count_publishers(topic) == 0:
                    why = (f"feedback = {prm.value!r}: no node publishes {topic} (running "
                           f"estimators: {', '.join(self._running_estimators()) or 'none'})")
            if why:
                return SetParametersResult(successful=False, reason=why)
            self._request_switch(str(prm.value), ASKED)
        return SetParametersResult(successful=True)

    # -- sources ----------------------------------------------------------------------

    def _subscribe(self, slot: str, source: str) -> None:
        """Subscribe ``slot`` ("fb" or "next") to ``source``'s topic (none: nothing)."""
        self._unsubscribe(slot)
        if source == NONE:
            return
        reader = self._readers[slot] = JointStateReader(("w2", "ms"), _topic_of(source))
        self.join.add(slot, required=slot == "fb" or not self.realtime)

        def on_feedback(raw: bytes) -> None:
            # Which slot the reader serves now: a pending source becomes the one in use.
            # An estimate's frame_id says its model and whether it is valid; the
            # validity travels with the value (a third element) to the switch.
            if self._readers.get("fb") is reader:
                t, v = reader.read(raw)
                model, ok = topics.split_estimate_frame(reader.frame_id)
                self.switch.received(model)
                self.join.offer("fb", t, (*v, 1.0 if ok else 0.0))
            elif self._readers.get("next") is reader:
                t, v = reader.read(raw)
                ok = topics.split_estimate_frame(reader.frame_id)[1]
                self.join.offer("next", t, (*v, 1.0 if ok else 0.0))
            # else: queued for a source swapped away from, not this source's value

        self._subs[slot] = self.raw_subscription(reader.topic, on_feedback)

    def _unsubscribe(self, slot: str) -> None:
        sub = self._subs.pop(slot, None)
        if sub is not None:
            self.destroy_subscription(sub)
        self._readers.pop(slot, None)
        self.join.drop(slot)

    def _request_switch(self, source: str, reason: str) -> None:
        """Begin a switch to ``source``: it takes effect at a sample both sources reached."""
        if self.switch.pending is not None:
            self._unsubscribe("next")
        self.switch.request(source, reason, time.monotonic())
        if source != NONE:
            self._subscribe("next", source)

    def _switched(self, ev: SwitchEvent) -> None:
        """The pending source is the one in use now: its subscription becomes "fb"."""
        self._codec = JointStateCodec(topics.COMMAND_NAMES, ev.new)
        self._unsubscribe("fb")
        if "next" in self._subs:
            # The pending source's subscription becomes the one in use: nothing is lost.
            self._subs["fb"] = self._subs.pop("next")
            self._readers["fb"] = self._readers.pop("next")
            self.join.rename("next", "fb")
            self.join.require("fb", True)
        self._event(ev)
        if self.get_parameter("feedback").value != ev.new:
            self.set_parameters([Parameter("feedback", value=ev.new)])

    def _event(self, ev: SwitchEvent) -> None:
        """Log a change of source, publish it latched on /twomass/events and /diagnostics."""
        t = ev.t_ns / 1e9
        self.get_logger().info(f"feedback {ev.old} -> {ev.new} at t = {t:.4f} s ({ev.reason})")
        self._events.publish_event(
            ev.kind, t, {"from": ev.old, "to": ev.new, "reason": ev.reason},
            level=OK if ev.kind == "feedback_switch" else WARN,
            message=f"feedback {ev.old} -> {ev.new}: {ev.reason}",
            values={"feedback": ev.new})

    # -- inputs -----------------------------------------------------------------------

    def _on_reference(self, raw: bytes) -> None:
        t, v = self._ref.read(raw)
        self.join.offer("ref", t, v)

    def _on_measurement(self, raw: bytes) -> None:
        t, v = self._meas.read(raw)
        if not self.realtime:
            self.sample_time(t)
        self.join.offer("w1", t, v)

    # -- stepping ---------------------------------------------------------------------

    def _step(self, t: int, v: dict[str, Values]) -> bool:
        """Compute and publish command(t); False (and the node ends) if it is not finite."""
        (w_ref,), (w1,) = v["ref"], v["w1"]
        fb, nxt = v.get("fb"), v.get("next")
        nxt_reader = self._readers.get("next")
        res = self.switch.step(t, w_ref, w1, _sample(fb), _sample(nxt),
                               topics.split_estimate_frame(nxt_reader.frame_id)[0]
                               if nxt_reader is not None else "")
        if res.event is not None:
            self._switched(res.event)
        if not math.isfinite(res.me_ref):
            self.finish(1, f"controller output is not finite at t = {t / 1e9:.4f} s "
                        f"(w_ref {w_ref}, w1 {w1}, w2 {res.w2}, ms {res.ms})")
            return False
        self._pub.publish(self._codec.encode_one(  # type: ignore[arg-type]
            t, (res.me_ref, res.w2, res.ms)))
        return True

    def _apply_changes(self) -> None:
        """At a sample boundary: take new design parameters, keeping the integrator."""
        if self.params.take_change() is not None:
            self.switch.set_params(self.params.cfg)

    def _silent_for(self, now: float) -> float | None:
        """How long the source in use has delivered nothing [s], None if it is not waited for."""
        if self.realtime:
            # Silent means the plant's samples move on without the source's: sample time,
            # so the end of the run (no samples at all) is no fault of the source.
            meas, fb = self.join.newest("w1"), self.join.newest("fb")
            if meas is None or self._rt_t0 is None:
                return None
            return (meas[0] - (fb[0] if fb is not None else self._rt_t_first)) / 1e9
        since = self.join.waiting_since
        if since is None or self.join.missing() != ["fb"]:
            return None
        return now - since

    def _watch_sources(self) -> None:
        """Fall back when the source in use is silent; give up a switch to a silent one."""
        now = time.monotonic()
        missing = self.join.missing() if not self.realtime else ["next"]
        got = self.switch.watch(now, next_missing="next" in missing and "fb" not in missing,
                                silent_for=self._silent_for(now), publishes=self._publishes)
        if isinstance(got, SwitchEvent):
            self._unsubscribe("next")
            self._event(got)
            self.set_parameters([Parameter("feedback", value=self.feedback)])
        elif got is not None:
            self._unsubscribe("next")
            if got != NONE:
                self._subscribe("next", got)
            if not self.realtime:
                # The silent source is no longer waited for; the fallback's value of this
                # sample (or none's) completes it.
                self.join.require("fb", False)
                self.join.try_step()

    def poll(self) -> None:
        """Apply parameter changes and watch the sources between callbacks."""
        self._apply_changes()
        self._watch_sources()
        if not self.realtime:
            self.join.try_step()
        elif self._rt_t0 is None and self.join.newest("w1") is not None:
            self.start_realtime()
            first = self.join.newest("w1")
            self._rt_t_first = first[0] if first is not None else 0

    def on_tick(self) -> None:
        """Real-time period: act on the newest reference, measurement and feedback."""
        j = self.join
        meas = j.newest("w1")
        # One command per measurement: with none new (a missed sample, the plant ended)
        # the plant holds the last command, and no stamp is published twice.
        if meas is None or meas[0] <= self._rt_used:
            return
        self._rt_used = meas[0]
        ref = j.newest("ref")
        values: dict[str, Values] = {"ref": ref[1] if ref else (0.0,), "w1": meas[1]}
        fb = j.newest("fb")
        if fb is not None:
            values["fb"] = fb[1]
        nxt = j.newest("next")
        # A new subscription is handed the source's history first: switch once its
        # values are current, not on a sample of a second ago.
        if nxt is not None and meas[0] - nxt[0] <= self.switch.timeout * 1e9:
            values["next"] = nxt[1]
        self._step(meas[0], values)


def _sample(v: Values | None) -> Sample | None:
    """A source's (w2, ms[, valid]) as the switch takes it."""
    if v is None:
        return None
    return Sample((v[0], v[1]), len(v) < 3 or v[2] > 0.5)


def main() -> None:
    """Console script ``twomass-controller``."""
    sys.exit(run_node(ControllerNode, prog="twomass-controller"))
