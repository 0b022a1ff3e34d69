"""``twomass-controller``: the PI speed controller with k1, k2 feedbacks as a ROS 2 node.

Lockstep: for sample k it waits for reference(k), measurement(k) and the feedback of
sample k (state(k) for ``feedback: true``, estimate(k) of the chosen estimator, nothing
for ``none``), then publishes command(k) with header.frame_id = the feedback source.
Real-time: every Ts it acts on the newest of each and stamps the command with the
measurement it used.

``feedback`` may be set while running. The new source is subscribed first and the
switch happens at the first sample for which both sources have delivered (make before
break); the integrator absorbs the difference the new source makes, so me_ref does not
jump (``twomass_control.transfer``). When the source in use stops delivering for
``feedback_timeout``, the controller falls back to ``feedback_fallback`` the same way,
and says so on /diagnostics and on the latched event topic /twomass/events. Design
parameters (w0, xi, ...) may be set too; they take effect at the next sample.
"""

from __future__ import annotations

import json
import math
import re
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription
from std_msgs.msg import String

from twomass_bags.codec import JointStateCodec
from twomass_common import scenarios, topics
from twomass_common.config import override
from twomass_common.errors import ConfigError
from twomass_control.controller import ControllerParams, SpeedController
from twomass_control.transfer import bumpless_integrator
from twomass_nodes.executor import run_node
from twomass_nodes.join import SampleJoin, Values
from twomass_nodes.params import ConfigParameters, declare_value
from twomass_nodes.qos import DIAGNOSTICS_QOS, EVENTS_QOS
from twomass_nodes.sample_node import DIAGNOSTICS, SampleNode
from twomass_nodes.wire import JointStateReader

__all__ = ["ControllerNode", "main"]

FEEDBACK_BUILTIN = ("true", "none")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_NO_FEEDBACK = (0.0, 0.0)  # w2, ms passed on when nothing is fed back (k1 = k2 = 0)
# feedback_timeout 0 picks these: in lockstep a wall-clock wait long enough for a busy
# machine's hiccups, so a healthy run stays deterministic; in real time longer than the
# delivery lags seen between two topics of one sample on an overloaded 2-core machine
# (above 0.1 s at a load of 12), still short against the drive's T1 = 0.2 s.
LOCKSTEP_TIMEOUT = 2.0  # s of wall-clock time
REALTIME_TIMEOUT_SAMPLES = 250
SWITCH_WAIT = 2.0  # s of wall-clock time a source being switched to has to deliver


def _topic_of(source: str) -> str:
    return topics.STATE if source == "true" else topics.estimate_topic(source)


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
        self.feedback: str = declare_value(
            self, "feedback", "true", "what feeds w2 and ms back: true (the plant's state), "
            "none (classical PI, k1 = k2 = 0) or an estimator name")
        self.fallback: str = declare_value(
            self, "feedback_fallback", "none", "source the controller falls back to when "
            "the one in use stops delivering: true, none or an estimator name")
        timeout = float(declare_value(
            self, "feedback_timeout", 0.0, "how long the source in use may stay silent "
            f"before the fallback (0: {LOCKSTEP_TIMEOUT:g} s of wall-clock time in "
            f"lockstep, {REALTIME_TIMEOUT_SAMPLES} periods in real time)", unit="s", lo=0.0,
            hi=3600.0))
        for name, value in (("feedback", self.feedback), ("feedback_fallback", self.fallback)):
            why = self._check_source_name(name, value)
            if why:
                raise ConfigError(f"parameter 'controller.{why}")
        self._set_timeout(timeout)
        self.add_on_set_parameters_callback(self._on_set)
        self.ctrl = SpeedController(self.params.cfg, feedbacks=self.feedback != "none")
        # Load the kernel now, not in the first real-time period.
        SpeedController(self.params.cfg).step(0.0, 0.0, 0.0, 0.0)

        self._ref = JointStateReader(topics.REFERENCE_NAMES, topics.REFERENCE)
        self._meas = JointStateReader(("w1",), topics.MEASUREMENT)
        self._pub = self.sample_publisher(topics.COMMAND)
        self._codec = JointStateCodec(topics.COMMAND_NAMES, self.feedback)
        self._events = self.create_publisher(String, topics.EVENTS, EVENTS_QOS)
        self._fault_diag = self._diag or self.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                               DIAGNOSTICS_QOS)
        self.raw_subscription(topics.REFERENCE, self._on_reference)
        self.raw_subscription(topics.MEASUREMENT, self._on_measurement)
        self.join = SampleJoin(self._step, Ts_ns=self.Ts_ns, realtime=self.realtime)
        self.join.add("ref")
        self.join.add("w1")
        # The source in use ("fb") and, while a switch is pending, the next one ("next").
        self._subs: dict[str, Subscription] = {}
        self._readers: dict[str, JointStateReader] = {}
        self._next: str | None = None  # source being switched to
        self._next_reason = ""
        self._next_since = 0.0  # monotonic time the switch was asked for
        self._last_fb: Values = _NO_FEEDBACK  # newest (w2, ms) used from the source in use
        self._rt_t_first = 0  # real time: stamp of the first measurement [ns]
        self._last_t = 0  # stamp of the last command [ns]
        # frame_id of the source in use as last applied, and as last received: a change
        # marks a new model of the same source (a reload)
        self._fb_frame = ""
        self._fb_frame_now = ""
        self._subscribe("fb", self.feedback)
        self.follow_sample_time()

    # -- parameters -------------------------------------------------------------------

    @staticmethod
    def _check_source_name(param: str, value: object) -> str:
        """A feedback source must be true, none, or an estimator name; returns why not."""
        if not isinstance(value, str) or not (value in FEEDBACK_BUILTIN or _NAME.match(value)):
            return (f"{param} = {value!r}: expected true, none or an estimator name "
                    "(letters, digits, _)")
        return ""

    def _set_timeout(self, seconds: float) -> None:
        if seconds > 0:
            self.timeout = seconds
        else:
            self.timeout = REALTIME_TIMEOUT_SAMPLES * self.Ts if self.realtime \
                else LOCKSTEP_TIMEOUT

    def _running_estimators(self) -> list[str]:
        return sorted(n for t, _ in self.get_topic_names_and_types()
                      if (n := topics.estimator_of(t)) is not None
                      and self.count_publishers(t) > 0)

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        """Accept a feedback source only if it is valid and someone publishes it."""
        for prm in params:
            if prm.name == "feedback_timeout":
                if isinstance(prm.value, (int, float)) and math.isfinite(prm.value) \
                        and prm.value >= 0:
                    self._set_timeout(float(prm.value))
                continue
            if prm.name not in ("feedback", "feedback_fallback"):
                continue
            why = self._check_source_name(prm.name, prm.value)
            if prm.name == "feedback_fallback":
                if why:
                    return SetParametersResult(successful=False, reason=why)
                self.fallback = str(prm.value)
                continue
            if prm.value == self.feedback:
                if self._next is not None and self._next_reason == "asked for":
                    self._unsubscribe("next")  # back to the source in use: nothing to do
                    self._next = None
                continue
            if not why and prm.value not in FEEDBACK_BUILTIN:
                topic = topics.estimate_topic(prm.value)
                if self.count_publishers(topic) == 0:
                    why = (f"feedback = {prm.value!r}: no node publishes {topic} (running "
                           f"estimators: {', '.join(self._running_estimators()) or 'none'})")
            if why:
                return SetParametersResult(successful=False, reason=why)
            self._request_switch(str(prm.value), "asked for")
        return SetParametersResult(successful=True)

    # -- sources ----------------------------------------------------------------------

    def _subscribe(self, slot: str, source: str) -> None:
        """Subscribe ``slot`` ("fb" or "next") to ``source``'s topic (none: nothing)."""
        self._unsubscribe(slot)
        if source == "none":
            return
        reader = self._readers[slot] = JointStateReader(("w2", "ms"), _topic_of(source))
        self.join.add(slot, required=slot == "fb" or not self.realtime)

        def on_feedback(raw: bytes) -> None:
            # Which slot the reader serves now: a pending source becomes the one in use.
            if self._readers.get("fb") is reader:
                t, v = reader.read(raw)
                self._fb_frame_now = reader.frame_id
                self.join.offer("fb", t, v)
            elif self._readers.get("next") is reader:
                t, v = reader.read(raw)
                self.join.offer("next", t, v)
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
        if self._next is not None:
            self._unsubscribe("next")
        self._next, self._next_reason, self._next_since = source, reason, time.monotonic()
        if source == "none":
            return  # nothing to wait for
        self._subscribe("next", source)

    def _complete_switch(self, t: int, w_ref: float, w1: float, old_fb: Values,
                         new_fb: Values) -> None:
        """Make the pending source the one in use at sample ``t``, without a bump."""
        assert self._next is not None
        old, new = self.feedback, self._next
        old_gains = self.ctrl.gains
        ctrl = SpeedController(self.params.cfg, feedbacks=new != "none")
        x_I = float(self.ctrl.integ[0])
        ctrl.integ[0] = bumpless_integrator(x_I, w_ref, w1, old=old_gains, old_fb=old_fb,
                                            new=ctrl.gains, new_fb=new_fb)
        self.ctrl = ctrl
        self.feedback = new
        self._codec = JointStateCodec(topics.COMMAND_NAMES, new)
        self._unsubscribe("fb")
        if "next" in self._subs:
            # The pending source's subscription becomes the one in use: nothing is lost.
            self._subs["fb"] = self._subs.pop("next")
            self._readers["fb"] = self._readers.pop("next")
            self.join.rename("next", "fb")
            self.join.require("fb", True)
            self._fb_frame = self._fb_frame_now = self._readers["fb"].frame_id
        self._next = None
        self._event("feedback_switch" if self._next_reason == "asked for"
                    else "feedback_fallback", t, old, new, self._next_reason)
        if self.get_parameter("feedback").value != new:
            self.set_parameters([Parameter("feedback", value=new)])

    def _event(self, kind: str, t: int, old: str, new: str, reason: str) -> None:
        """Log a change of source, publish it latched on /twomass/events and /diagnostics."""
        self.get_logger().info(f"feedback {old} -> {new} at t = {t / 1e9:.4f} s ({reason})")
        info = {"event": kind, "node": self.get_fully_qualified_name(), "t": t / 1e9,
                "from": old, "to": new, "reason": reason}
        self._events.publish(String(data=json.dumps(info, sort_keys=True)))
        level = DiagnosticStatus.OK if kind == "feedback_switch" else DiagnosticStatus.WARN
        status = DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                                  hardware_id="twomass", message=f"feedback {old} -> {new}: "
                                  f"{reason}", values=[KeyValue(key="feedback", value=new)])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._fault_diag.publish(msg)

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
        fb = v.get("fb", self._last_fb if self.feedback != "none" else _NO_FEEDBACK)
        if self._next is not None and (self._next == "none" or "next" in v):
            self._complete_switch(t, w_ref, w1, fb, v.get("next", _NO_FEEDBACK))
            fb = v.get("next", _NO_FEEDBACK)
        elif self._fb_frame_now != self._fb_frame and self.feedback != "none":
            # The same source with another model (a reload): absorb its step too.
            self.ctrl.integ[0] = bumpless_integrator(
                float(self.ctrl.integ[0]), w_ref, w1, old=self.ctrl.gains,
                old_fb=self._last_fb, new=self.ctrl.gains, new_fb=fb)
            self._fb_frame = self._fb_frame_now
        w2, ms = fb
        me_ref = self.ctrl.step(w_ref, w1, w2, ms)
        if not math.isfinite(me_ref):
            self.finish(1, f"controller output is not finite at t = {t / 1e9:.4f} s "
                        f"(w_ref {w_ref}, w1 {w1}, w2 {w2}, ms {ms})")
            return False
        self._pub.publish(self._codec.encode_one(t, (me_ref, w2, ms)))  # type: ignore[arg-type]
        if self.feedback != "none":
            self._last_fb = fb
        self._last_t = t
        return True

    def _apply_changes(self) -> None:
        """At a sample boundary: take new design parameters, keeping the integrator."""
        new_cfg = self.params.take_change()
        if new_cfg is None:
            return
        integ = float(self.ctrl.integ[0])
        self.ctrl = SpeedController(self.params.cfg, feedbacks=self.feedback != "none")
        self.ctrl.integ[0] = integ

    def _watch_sources(self) -> None:
        """Fall back when the source in use is silent; give up a switch to a silent one."""
        now = time.monotonic()
        # A new source gets at least SWITCH_WAIT to be matched and deliver: subscribing
        # takes a discovery round, which a loaded machine can stretch beyond a timeout
        # that suits a source already flowing.
        switch_wait = max(self.timeout, SWITCH_WAIT)
        if self._next is not None and self._next != "none" \
                and now - self._next_since > switch_wait:
            missing = self.join.missing() if not self.realtime else ["next"]
            if "next" in missing and "fb" not in missing:
                name = self._next
                self._unsubscribe("next")
                self._next = None
                self._event("switch_refused", self._last_t, self.feedback, name,
                            f"{name} delivered nothing within {switch_wait:g} s")
                self.set_parameters([Parameter("feedback", value=self.feedback)])
                return
        if self.feedback == "none" or (self._next is not None and self._next_reason !=
                                       "asked for"):
            return
        if self.realtime:
            # Silent means the plant's samples move on without the source's: sample time,
            # so the end of the run (no samples at all) is no fault of the source.
            meas, fb = self.join.newest("w1"), self.join.newest("fb")
            silent = meas is not None and self._rt_t0 is not None and (
                meas[0] - (fb[0] if fb is not None else self._rt_t_first)) > \
                self.timeout * 1e9
        else:
            since = self.join.waiting_since
            silent = since is not None and now - since > self.timeout \
                and self.join.missing() == ["fb"]
        if silent:
            target = self.fallback
            if target not in FEEDBACK_BUILTIN and \
                    self.count_publishers(topics.estimate_topic(target)) == 0:
                target = "none"
            if target == self.feedback:
                target = "none"
            reason = (f"{self.feedback} delivered nothing for {self.timeout:g} s; "
                      f"fallback {target}")
            if self._next is not None:
                self._unsubscribe("next")
            self._request_switch(target, reason)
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
        if meas is None:
            return
        ref = j.newest("ref")
        values: dict[str, Values] = {"ref": ref[1] if ref else (0.0,), "w1": meas[1]}
        fb = j.newest("fb")
        if fb is not None:
            values["fb"] = fb[1]
        nxt = j.newest("next")
        # A new subscription is handed the source's history first: switch once its
        # values are current, not on a sample of a second ago.
        if nxt is not None and meas[0] - nxt[0] <= self.timeout * 1e9:
            values["next"] = nxt[1]
        self._step(meas[0], values)


def main() -> None:
    """Console script ``twomass-controller``."""
    sys.exit(run_node(ControllerNode, prog="twomass-controller"))
