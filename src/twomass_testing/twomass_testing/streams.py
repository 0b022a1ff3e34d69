"""The test's own rclpy node: topics recorded into arrays, parameters, services."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from twomass_common.dds import use_twomass_profiles
from twomass_nodes.executor import make_executor
from twomass_nodes.wire import JointStateReader

__all__ = ["RosClient", "Stream"]

# Reliable and transient local, as the sample topics: a stream recorded from a late
# start still holds the samples the publisher keeps (up to 1000).
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Stream:
    """The JointStates of one topic as they arrive: stamps, values, frame ids."""

    def __init__(self, topic: str, names: tuple[str, ...]) -> None:
        """Collect the signals ``names`` of ``topic``."""
        self.topic = topic
        self.names = names
        self._t: list[int] = []
        self._v: list[tuple[float, ...]] = []
        self.frame_ids: list[str] = []
        self._reader = JointStateReader(names, topic)

    def _on_raw(self, raw: bytes) -> None:
        t, v = self._reader.read(raw)
        self._t.append(t)
        self._v.append(v)
        self.frame_ids.append(self._reader.frame_id)

    def __len__(self) -> int:
        """Messages received so far."""
        return len(self._t)

    @property
    def t_ns(self) -> np.ndarray:
        """Stamps [ns] in arrival order."""
        return np.asarray(self._t, dtype=np.int64)

    @property
    def values(self) -> np.ndarray:
        """[N, len(names)] values in arrival order."""
        return np.asarray(self._v, dtype=np.float64).reshape(len(self._v), len(self.names))

    def __getitem__(self, name: str) -> np.ndarray:
        """The column of signal ``name``."""
        return self.values[:, self.names.index(name)]


class RosClient:
    """An rclpy node of the test on its own domain, spun only while the test waits."""

    def __init__(self, domain_id: int) -> None:
        """Initialise rclpy in a context of its own on ``domain_id``."""
        use_twomass_profiles()
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(f"twomass_test_{id(self) % 100000}",
                                      context=self.context)
        self.executor = make_executor_for(self.context)
        self.executor.add_node(self.node)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def spin(self, seconds: float) -> None:
        """Serve the node's callbacks for ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str = "") -> None:
        """Spin until ``done()``; an AssertionError naming ``what`` after ``timeout`` s."""
        end = time.monotonic() + timeout
        while not done():
            if time.monotonic() > end:
                raise AssertionError(f"not within {timeout:g} s: {what or done}")
            self.executor.spin_once(timeout_sec=0.05)

    def record(self, topic: str, names: tuple[str, ...]) -> Stream:
        """Record the signals ``names`` of the JointState topic ``topic`` from now on."""
        stream = Stream(topic, names)
        self.node.create_subscription(JointState, topic, stream._on_raw, STREAM_QOS, raw=True)
        return stream

    def wait_for(self, stream: Stream, condition: Callable[[Stream], bool],
                 timeout: float, what: str = "") -> Stream:
        """Spin until ``condition(stream)`` holds; the stream."""
        self.spin_until(lambda: condition(stream), timeout,
                        what or f"condition on {stream.topic}")
        return stream

    def set_parameters(self, node: str, values: dict[str, Any],
                       timeout: float = 10.0) -> list[tuple[bool, str]]:
        """Call ``NODE/set_parameters`` (rcl_interfaces/SetParameters); (successful, reason)."""
        client = self.node.create_client(SetParameters, f"{node}/set_parameters")
        try:
            self.spin_until(client.service_is_ready, timeout, f"{node}/set_parameters")
            req = SetParameters.Request(parameters=[
                ParameterMsg(name=k, value=Parameter(k, value=v).get_parameter_value())
                for k, v in values.items()])
            fut = client.call_async(req)
            self.spin_until(fut.done, timeout, f"answer of {node}/set_parameters")
            return [(r.successful, r.reason) for r in fut.result().results]
        finally:
            self.node.destroy_client(client)


def make_executor_for(context: Context) -> Any:
    """The events executor of the project, on ``context``."""
    from rclpy.experimental import EventsExecutor

    if context is rclpy.get_default_context():
        return make_executor()
    return EventsExecutor(context=context)
