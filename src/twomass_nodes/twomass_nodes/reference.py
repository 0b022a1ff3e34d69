"""``twomass-reference``: plays the scenario's speed reference w_ref(k).

Lockstep: publishes w_ref(k) when the plant's /clock for sample k arrives. Real-time:
starts with the plant's first measurement and publishes every Ts of wall-clock time.
Past the scenario's end the last value holds. ``follow_scenario`` (real time, may be set
while running): false stops publishing, so that another publisher's w_ref holds (a
manual setpoint from a Foxglove client through ``twomass view --allow-publish``).
"""

from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock

from twomass_bags.codec import JointStateCodec
from twomass_common import scenarios, topics
from twomass_nodes.executor import run_node
from twomass_nodes.join import SampleJoin, Values
from twomass_nodes.params import declare_value
from twomass_nodes.sample_node import SampleNode
from twomass_nodes.wire import clock_stamp

__all__ = ["ReferenceNode", "main"]


class ReferenceNode(SampleNode):
    """Speed reference generator: the scenario's w_ref at each sample."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare scenario and Ts, compute the reference, wire the topics."""
        super().__init__("reference", **kwargs)  # kwargs: rclpy Node options (twomass-nodes)
        scen = scenarios.load(declare_value(
            self, "scenario", "closed_loop", "built-in scenario or scenario YAML file whose "
            "w_ref is played", read_only=True))
        Ts = declare_value(self, "Ts", 0.001, "sampling period", unit="s", lo=1e-6,
                           read_only=True)
        self.set_period(float(Ts))
        self.follow_scenario = bool(declare_value(
            self, "follow_scenario", True, "real time: publish the scenario's w_ref every "
            "period (false: another publisher sets w_ref, e.g. a Foxglove client)"))
        self.add_on_set_parameters_callback(self._on_set)
        self.w_ref, _, _ = scen.samples(self.Ts)  # p.u. per sample
        self._codec = JointStateCodec(topics.REFERENCE_NAMES)
        self._pub = self.sample_publisher(topics.REFERENCE)
        self.join = SampleJoin(self._on_sample, Ts_ns=self.Ts_ns, realtime=False,
                               first_t=None)
        self.join.add("clock")
        self._k = 0
        self._start_sub: Subscription | None = None
        if self.realtime:
            self._start_sub = self.raw_subscription(topics.MEASUREMENT, self._on_measurement)
        else:
            self.raw_subscription(topics.CLOCK, self._on_clock, Clock)
            self.follow_sample_time()

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name != "follow_scenario":
                continue
            if not isinstance(p.value, bool):
                return SetParametersResult(successful=False, reason="follow_scenario: "
                                           "expected true or false")
            if not p.value and not self.realtime:
                # Lockstep waits for w_ref(k) from this node at every sample.
                return SetParametersResult(successful=False, reason="follow_scenario: "
                                           "lockstep needs the scenario's w_ref at every "
                                           "sample (false works in real time only)")
            self.follow_scenario = p.value
        return SetParametersResult(successful=True)

    def _publish(self, t_ns: int) -> None:
        """Publish w_ref at sample time ``t_ns``."""
        k = min(int(round(t_ns / self.Ts_ns)), self.w_ref.size - 1)
        self._pub.publish(self._codec.encode_one(  # type: ignore[arg-type]
            t_ns, (float(self.w_ref[k]),)))

    def _on_clock(self, raw: bytes) -> None:
        """Lockstep: sample k began; its reference is due."""
        self.join.offer("clock", clock_stamp(raw), ())

    def _on_sample(self, t_ns: int, _: dict[str, Values]) -> bool:
        self.sample_time(t_ns)
        self._publish(t_ns)
        return True

    def _on_measurement(self, raw: bytes) -> None:
        """Real-time: the plant's first sample starts the reference's own schedule."""
        self.start_realtime()

    def poll(self) -> None:
        """Once started, the measurements are of no further use here."""
        if self._rt_t0 is not None and self._start_sub is not None:
            self.destroy_subscription(self._start_sub)
            self._start_sub = None

    def on_tick(self) -> None:
        """Real-time period: the next sample of the reference."""
        if self.follow_scenario:
            self._publish(self._k * self.Ts_ns)
        self._k += 1


def main() -> None:
    """Console script ``twomass-reference``."""
    sys.exit(run_node(ReferenceNode, prog="twomass-reference"))
