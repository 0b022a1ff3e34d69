"""``twomass-controller``: the PI speed controller with k1, k2 feedbacks as a ROS 2 node.

Lockstep: for sample k it waits for reference(k), measurement(k) and the feedback of
sample k (state(k) for ``feedback: true``, estimate(k) of the chosen estimator, nothing
for ``none``), then publishes command(k) with header.frame_id = the feedback source.
Real-time: every Ts it acts on the newest of each and stamps the command with the
measurement it used. ``feedback`` and the design parameters (w0, xi, ...) may be set
while running; the change takes effect at the next sample, the integrator is kept.
"""

from __future__ import annotations

import math
import re
import sys
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription

from twomass_bags.codec import JointStateCodec
from twomass_common import scenarios, topics
from twomass_common.config import override
from twomass_common.errors import ConfigError
from twomass_control.controller import ControllerParams, SpeedController
from twomass_nodes.executor import run_node
from twomass_nodes.join import SampleJoin, Values
from twomass_nodes.params import ConfigParameters, declare_value
from twomass_nodes.sample_node import SampleNode
from twomass_nodes.wire import JointStateReader

__all__ = ["ControllerNode", "main"]

FEEDBACK_BUILTIN = ("true", "none")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_NO_FEEDBACK = (0.0, 0.0)  # w2, ms passed on when nothing is fed back (k1 = k2 = 0)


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
        why = self._check_feedback_name(self.feedback)
        if why:
            raise ConfigError(f"parameter 'controller.{why}")
        self.add_on_set_parameters_callback(self._on_set)
        self._pending_fb: str | None = None
        self.ctrl = SpeedController(self.params.cfg, feedbacks=self.feedback != "none")
        # Load the JIT kernel now, not in the first real-time period.
        SpeedController(self.params.cfg).step(0.0, 0.0, 0.0, 0.0)

        self._ref = JointStateReader(topics.REFERENCE_NAMES, topics.REFERENCE)
        self._meas = JointStateReader(("w1",), topics.MEASUREMENT)
        self._pub = self.sample_publisher(topics.COMMAND)
        self._codec = JointStateCodec(topics.COMMAND_NAMES, self.feedback)
        self.raw_subscription(topics.REFERENCE, self._on_reference)
        self.raw_subscription(topics.MEASUREMENT, self._on_measurement)
        self._fb_sub: Subscription | None = None
        self._fb = JointStateReader(("w2", "ms"))
        self.join = SampleJoin(self._step, Ts_ns=self.Ts_ns, realtime=self.realtime)
        self._rt_fb: Values = _NO_FEEDBACK
        self.join.add("ref")
        self.join.add("w1")
        self._subscribe_feedback()
        self.follow_sample_time()

    # -- parameters -------------------------------------------------------------------

    @staticmethod
    def _check_feedback_name(value: object) -> str:
        """A feedback source must be true, none, or an estimator name; returns why not."""
        if not isinstance(value, str) or not (value in FEEDBACK_BUILTIN or _NAME.match(value)):
            return (f"feedback = {value!r}: expected true, none or an estimator name "
                    "(letters, digits, _)")
        return ""

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        """Accept a new feedback source only if it is valid and someone publishes it."""
        for prm in params:
            if prm.name != "feedback" or prm.value == self.feedback:
                continue
            why = self._check_feedback_name(prm.value)
            if not why and prm.value not in FEEDBACK_BUILTIN:
                topic = topics.estimate_topic(prm.value)
                if self.count_publishers(topic) == 0:
                    running = sorted(n for t, _ in self.get_topic_names_and_types()
                                     if (n := topics.estimator_of(t)) is not None)
                    why = (f"feedback = {prm.value!r}: no node publishes {topic} (running "
                           f"estimators: {', '.join(running) or 'none'})")
            if why:
                return SetParametersResult(successful=False, reason=why)
            self._pending_fb = prm.value
        return SetParametersResult(successful=True)

    def _subscribe_feedback(self) -> None:
        """(Re)subscribe to the topic of the current feedback source."""
        if self._fb_sub is not None:
            self.destroy_subscription(self._fb_sub)
            self._fb_sub = None
        self.join.drop("fb")
        if self.feedback == "none":
            return
        self.join.add("fb")
        topic = topics.STATE if self.feedback == "true" else topics.estimate_topic(
            self.feedback)
        reader = self._fb = JointStateReader(("w2", "ms"), topic)

        def on_feedback(raw: bytes) -> None:
            self._on_feedback(raw, reader)

        self._fb_sub = self.raw_subscription(topic, on_feedback)

    def _apply_changes(self) -> None:
        """At a sample boundary: swap the feedback source, take new design parameters."""
        new_cfg = self.params.take_change()
        fb = self._pending_fb
        if new_cfg is None and fb is None:
            return
        if fb is not None:
            self._pending_fb = None
            self.get_logger().info(f"feedback {self.feedback} -> {fb} from t = "
                                   f"{(self.join.next_t or 0) / 1e9:.4f} s")
            self.feedback = fb
            self._codec = JointStateCodec(topics.COMMAND_NAMES, fb)
            self._subscribe_feedback()
        integ = self.ctrl.integ
        self.ctrl = SpeedController(self.params.cfg, feedbacks=self.feedback != "none")
        self.ctrl.integ = integ

    # -- inputs -----------------------------------------------------------------------

    def _on_reference(self, raw: bytes) -> None:
        t, v = self._ref.read(raw)
        self.join.offer("ref", t, v)

    def _on_measurement(self, raw: bytes) -> None:
        t, v = self._meas.read(raw)
        if not self.realtime:
            self.sample_time(t)
        self.join.offer("w1", t, v)

    def _on_feedback(self, raw: bytes, reader: JointStateReader) -> None:
        if reader is not self._fb:
            return  # queued for the source swapped away from: not this source's value
        t, v = reader.read(raw)
        self.join.offer("fb", t, v)

    # -- stepping ---------------------------------------------------------------------

    def _step(self, t: int, v: dict[str, Values]) -> bool:
        """Compute and publish command(t); False (and the node ends) if it is not finite."""
        (w_ref,), (w1,) = v["ref"], v["w1"]
        w2, ms = v.get("fb", _NO_FEEDBACK)
        me_ref = self.ctrl.step(w_ref, w1, w2, ms)
        if not math.isfinite(me_ref):
            self.finish(1, f"controller output is not finite at t = {t / 1e9:.4f} s "
                        f"(w_ref {w_ref}, w1 {w1}, w2 {w2}, ms {ms})")
            return False
        self._pub.publish(self._codec.encode_one(t, (me_ref, w2, ms)))  # type: ignore[arg-type]
        return True

    def poll(self) -> None:
        """Apply parameter changes between callbacks (the first sample not yet commanded)."""
        self._apply_changes()
        if not self.realtime:
            self.join.try_step()
        elif self._rt_t0 is None and self.join.newest("w1") is not None:
            self.start_realtime()

    def on_tick(self) -> None:
        """Real-time period: act on the newest reference, measurement and feedback."""
        j = self.join
        meas = j.newest("w1")
        if meas is None:
            return
        ref, fb = j.newest("ref"), j.newest("fb")
        if fb is not None:
            self._rt_fb = fb[1]
        values = {"ref": ref[1] if ref else (0.0,), "w1": meas[1]}
        if self.feedback != "none":
            # Until a new source delivers, its predecessor's newest value holds.
            values["fb"] = self._rt_fb
        self._step(meas[0], values)


def main() -> None:
    """Console script ``twomass-controller``."""
    sys.exit(run_node(ControllerNode, prog="twomass-controller"))
