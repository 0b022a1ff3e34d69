"""The run's connection graph for Foxglove's Topic Graph panel: nodes, publishers, subscribers.

Built from ROS discovery (who publishes and who subscribes each topic) every look for
new topics, and sent only when it changed and a client follows it: an estimator that
joins or leaves shows up within a discovery period. The viewer's own nodes and the
CLI's short-lived ones are left out, and so are /rosout and /parameter_events, which
every node has: the graph is the run's.
"""

from __future__ import annotations

from collections.abc import Callable

import foxglove
from rclpy.node import Node

__all__ = ["GraphKey", "connection_graph", "graph_key"]

# ROS's own topics every node has: in the graph they would only hide the run's.
_INFRASTRUCTURE = frozenset({"/rosout", "/parameter_events"})
# topic -> (publishing nodes, subscribing nodes)
GraphKey = tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...]


def _fqn(name: str, ns: str) -> str:
    return f"{ns.rstrip('/')}/{name}" if ns not in ("", "/") else f"/{name}"


def graph_key(node: Node, own: Callable[[str], bool]) -> GraphKey:
    """Every topic with the nodes that publish and subscribe it (``own`` ones left out)."""
    out = []
    for topic, _types in sorted(node.get_topic_names_and_types()):
        if topic in _INFRASTRUCTURE:
            continue
        pubs = tuple(sorted({f for i in node.get_publishers_info_by_topic(topic)
                             if not own(f := _fqn(i.node_name, i.node_namespace))}))
        subs = tuple(sorted({f for i in node.get_subscriptions_info_by_topic(topic)
                             if not own(f := _fqn(i.node_name, i.node_namespace))}))
        if pubs or subs:
            out.append((topic, pubs, subs))
    return tuple(out)


def connection_graph(key: GraphKey) -> foxglove.ConnectionGraph:
    """The SDK's graph of ``key``."""
    graph = foxglove.ConnectionGraph()
    for topic, pubs, subs in key:
        if pubs:
            graph.set_published_topic(topic, list(pubs))
        if subs:
            graph.set_subscribed_topic(topic, list(subs))
    return graph
