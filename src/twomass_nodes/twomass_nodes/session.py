"""A short-lived node of a command-line tool, after a moment of discovery."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rclpy.node import Node

from twomass_nodes.executor import make_executor, spin_until

__all__ = ["CLI_NODE_PREFIX", "graph_view", "services_view", "session"]

CLI_NODE_PREFIX = "twomass_cli_"
SETTLE_STILL = 1.0  # s without news that count as "discovery has settled"
SETTLE_MAX = 8.0  # s at most spent waiting for that


def graph_view(node: Node) -> tuple[Any, ...]:
    """What discovery has found so far: nodes and topics."""
    return (tuple(sorted(node.get_node_names_and_namespaces())),
            tuple(sorted((t, tuple(ty)) for t, ty in node.get_topic_names_and_types())))


def services_view(node: Node) -> tuple[Any, ...]:
    """The nodes and the services each of them offers."""
    return tuple(sorted((n, ns, tuple(sorted(
        s for s, _ in node.get_service_names_and_types_by_node(n, ns))))
        for n, ns in node.get_node_names_and_namespaces()))


@contextmanager
def session(wait: float, *, settle: Callable[[Node], Any] | None = None
            ) -> Iterator[tuple[Node, Any]]:
    """A node and its executor, after ``wait`` s of discovery.

    ``settle``: then also until ``settle(node)`` (a view of the graph) has not changed
    for a second; discovery trickles in, more so on a busy machine. Listings want it;
    a command aimed at one node or topic waits for that one instead.
    """
    rclpy.init(args=[])
    node = rclpy.create_node(f"{CLI_NODE_PREFIX}{os.getpid()}")
    ex = make_executor()
    ex.add_node(node)
    try:
        spin_until(ex, lambda: False, wait)
        if settle is not None:
            seen, still, end = settle(node), time.monotonic(), time.monotonic() + SETTLE_MAX
            while time.monotonic() - still < SETTLE_STILL and time.monotonic() < end:
                spin_until(ex, lambda: False, 0.1)
                now = settle(node)
                if now != seen:
                    seen, still = now, time.monotonic()
        yield node, ex
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
