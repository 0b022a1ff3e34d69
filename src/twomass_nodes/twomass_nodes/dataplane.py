"""The compiled sample path: JointState samples through rcl, beside rclpy on one node.

``Reader(node, topic, depth=1000, transient_local=True)`` waits (``wait(timeout_s)``,
with the GIL released) and takes (``take()`` -> ``(t_ns, positions)`` or None);
``Writer(node, topic, names, depth=1000, transient_local=True)`` publishes
(``publish(t_ns, values)``). Both work on the rcl node of an rclpy ``Node``, so the
node keeps its parameters, services and lifecycle in rclpy; both must be closed
(``close()``) before that node is destroyed. Their QoS is the topic contract's sample
profile (reliable, keep last ``depth``, transient local or volatile), so they match
rclpy's endpoints on the same topics. The C source is ``csrc/dataplane.c``;
``bench/bench_dataplane.py`` compares it with rclpy as the nodes use it.

The extension is optional (built where the ROS headers are in the environment):
``AVAILABLE`` says whether it is here.
"""

from __future__ import annotations

from typing import Any

import rclpy  # noqa: F401  (loads librcl and the message libraries the extension uses)

__all__ = ["AVAILABLE", "Reader", "Writer"]

try:
    from twomass_nodes._dataplane import Reader, Writer
    AVAILABLE = True
except ImportError:  # built without it
    Reader: Any = None  # type: ignore[no-redef]
    Writer: Any = None  # type: ignore[no-redef]
    AVAILABLE = False
