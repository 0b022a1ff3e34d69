"""A node's events: one JSON line latched on /twomass/events, one status on /diagnostics."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.publisher import Publisher
from std_msgs.msg import String

from twomass_common import topics
from twomass_nodes.qos import DIAGNOSTICS_QOS, EVENTS_QOS
from twomass_nodes.sample_node import DIAGNOSTICS

__all__ = ["EventPublisher"]

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN


class EventPublisher:
    """Publishes what happened to a node for a recorder and for a diagnostics viewer."""

    def __init__(self, node: Node, diagnostics: Publisher | None = None) -> None:
        """Publishers on ``node``; ``diagnostics``: the node's own /diagnostics one, if any."""
        self._node = node
        self._events = node.create_publisher(String, topics.EVENTS, EVENTS_QOS)
        self._diag = diagnostics or node.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                          DIAGNOSTICS_QOS)

    def publish_event(self, kind: str, t: float, fields: Mapping[str, Any], *,
                      level: bytes, message: str, values: Mapping[str, str]) -> None:
        """Publish event ``kind`` at sample time ``t`` [s] with ``fields``, and its status."""
        node = self._node
        name = node.get_fully_qualified_name()
        info = {"event": kind, "node": name, "t": t, **fields}
        self._events.publish(String(data=json.dumps(info, sort_keys=True)))
        status = DiagnosticStatus(level=level, name=name, hardware_id="twomass",
                                  message=message,
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = node.get_clock().now().to_msg()
        self._diag.publish(msg)
