"""``twomass-estimator``: any registered estimator as a ROS 2 node.

Subscribes /twomass/measurement only (never the true state) and publishes
/twomass/estimate/<estimator> [w2, ms] with the stamp of the measurement it used.
Lockstep: one step per measured sample. Real-time: one step every Ts of wall-clock
time on the newest measurement.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from twomass_bags.codec import JointStateCodec
from twomass_common import topics
from twomass_common.config import to_dict
from twomass_estimators import registry
from twomass_nodes.executor import run_node
from twomass_nodes.join import SampleJoin, Values
from twomass_nodes.params import ConfigParameters, declare_value
from twomass_nodes.sample_node import SampleNode
from twomass_nodes.wire import JointStateReader

__all__ = ["EstimatorNode", "main"]


class EstimatorNode(SampleNode):
    """Estimates (w2, ms) from the measured w1 and me, sample by sample."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare the parameters, create the estimator, wire the topics."""
        super().__init__("estimator", **kwargs)  # kwargs: rclpy Node options (twomass-nodes)
        name = declare_value(self, "estimator", "", "registered estimator name (e.g. "
                             "nn_ff, kalman)", read_only=True)
        model = declare_value(self, "model", "", "model file of a network (empty: the one "
                              "trained for the preset)", read_only=True)
        preset = declare_value(self, "preset", "rig", "measurement preset of the run",
                               read_only=True)
        kind, file = str(name) or "(empty)", str(model) or None
        # An estimator with a typed config (kalman, luenberger) gets one read-only ROS
        # parameter per field, described and range-checked, overridable with -p.
        cfg = registry.config_of(kind, preset=str(preset), model=file)
        options = {}
        if cfg is not None:
            options = to_dict(ConfigParameters(self, cfg, kind, read_only=True).cfg)
        self.est = registry.create(kind, preset=str(preset), model=file, **options)
        # The sampling period: the config's own field where it has one (its model is
        # discretised at it), else a parameter of the node (real-time stepping).
        Ts = options.get("Ts") or declare_value(
            self, "Ts", 0.001, "sampling period (real-time stepping)", unit="s", lo=1e-6,
            read_only=True)
        self.set_period(float(Ts))
        self.est.reset()
        self.topic = topics.estimate_topic(self.est.name)
        self._codec = JointStateCodec(topics.ESTIMATE_NAMES)
        self._meas = JointStateReader(("w1", "me"), topics.MEASUREMENT)
        self._pub = self.sample_publisher(self.topic)
        self.raw_subscription(topics.MEASUREMENT, self._on_measurement)
        self.follow_sample_time()
        # A node started while the run goes on joins at the first sample it sees.
        self.join = SampleJoin(self._step, Ts_ns=self.Ts_ns, realtime=self.realtime,
                               first_t=None)
        self.join.add("meas")

    def _step(self, t: int, v: dict[str, Values]) -> bool:
        """One estimator step; a non-finite estimate ends the node instead of spreading."""
        w2, ms = self.est.step(*v["meas"])
        if not (math.isfinite(w2) and math.isfinite(ms)):
            self.finish(1, f"estimator {self.est.name!r} returned a non-finite estimate "
                        f"at t = {t / 1e9:.4f} s")
            return False
        self._pub.publish(self._codec.encode_one(t, (w2, ms)))  # type: ignore[arg-type]
        return True

    def _on_measurement(self, raw: bytes) -> None:
        t, v = self._meas.read(raw)
        if self.realtime:
            self.start_realtime()
        else:
            self.sample_time(t)
        self.join.offer("meas", t, v)

    def on_tick(self) -> None:
        """Real-time period: step on the newest measurement."""
        newest = self.join.newest("meas")
        if newest is not None:
            self._step(newest[0], {"meas": newest[1]})


def main() -> None:
    """Console script ``twomass-estimator``."""
    sys.exit(run_node(EstimatorNode, prog="twomass-estimator"))
