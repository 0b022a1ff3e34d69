"""The compiled sample path: messages through rcl, beside rclpy on one node.

- ``Reader(node, topic, depth=1000, transient_local=True)`` waits for JointState samples
  (``wait(timeout_s)``, with the GIL released) and takes them (``take()`` ->
  ``(t_ns, positions)`` or None).
- ``Writer(node, topic, names, depth=1000, transient_local=True)`` publishes them
  (``publish(t_ns, values)``).
- ``Taker(node)`` takes the serialized messages of any number of topics of any type in
  one call, for a node that wants the bytes and no wake-up per message (the recorder):
  ``add(topic, type_support(cls), reliable, transient_local, depth)`` -> index, then
  ``take(most)`` -> ``[(index, cdr, received_ns), ...]``; ``remove(index)`` ends one.
- ``Watchdog(timeout_s, message, code)`` ends the process (``message`` on stderr, exit
  ``code``) when ``pet()`` has not been called for ``timeout_s``: its thread never takes
  the GIL, so it still runs when a thread holding the GIL is stuck in a library.

All work on the rcl node of an rclpy ``Node``, so the node keeps its parameters,
services and lifecycle in rclpy; all must be closed (``close()``) before that node is
destroyed. Reader and Writer use the topic contract's sample QoS (reliable, keep last
``depth``, transient local or volatile), so they match rclpy's endpoints on the same
topics. The C source is ``csrc/dataplane.c``; ``bench/bench_dataplane.py`` compares it
with rclpy as the nodes use it.

The extension is optional (built where the ROS headers are in the environment):
``AVAILABLE`` says whether it is here.
"""

from __future__ import annotations

from typing import Any

import rclpy  # noqa: F401  (loads librcl and the message libraries the extension uses)
from rclpy.type_support import check_for_type_support

__all__ = ["AVAILABLE", "Reader", "Taker", "Watchdog", "Writer", "type_support"]

try:
    from twomass_nodes._dataplane import Reader, Taker, Watchdog, Writer
    AVAILABLE = True
except ImportError:  # built without it
    Reader: Any = None  # type: ignore[no-redef]
    Writer: Any = None  # type: ignore[no-redef]
    Taker: Any = None  # type: ignore[no-redef]
    Watchdog: Any = None  # type: ignore[no-redef]
    AVAILABLE = False


def type_support(cls: Any) -> Any:
    """The C type support of message class ``cls``, as a capsule (what rclpy hands rcl).

    rclpy has no public getter: it reads the same attribute of the class's metaclass,
    which the generated message code defines once the type support is imported.
    """
    check_for_type_support(cls)
    return type(cls)._TYPE_SUPPORT
