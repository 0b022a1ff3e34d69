"""The launcher's own node: what is up on the domain, what each node offers, what it reports.

It answers the launcher's questions about the ROS graph (which nodes are up, which of
this graph's publications and subscriptions are still missing, whether another graph
runs on the domain), keeps the nodes' periodic timing reports from
``topics.DIAGNOSTICS`` and the plant's end-of-run record from ``topics.RUN_END``, and
serves the launcher's parameter client and publishers.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from twomass_bringup.graph import NodeLaunch
from twomass_common import topics

__all__ = ["LAUNCHER_PREFIX", "Discovery"]

LAUNCHER_PREFIX = "twomass_launch_"  # node name of a launcher that starts a plant

# Every launcher node this process made: an earlier run of this same process
# (run_graph returns only once a run is over) whose departure discovery has not passed
# on yet is no other graph.
_OWN: set[str] = set()


@functools.cache
def _process_start_us() -> int:
    """When this process started, in us since the epoch (now, where /proc does not say).

    The process's start, not the moment its run is planned: importing and planning take
    seconds on a loaded machine, long enough to swap two launchers started 0.3 s apart.
    """
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        ticks = int(fields[19])  # starttime: clock ticks after boot
        since = time.clock_gettime_ns(time.CLOCK_BOOTTIME) - ticks * 10**9 // os.sysconf(
            "SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        since = 0
    return (time.time_ns() - since) // 1000


class Discovery:
    """The launcher's node and its executor, for the graph ``nodes`` (``local`` start here)."""

    def __init__(self, nodes: list[NodeLaunch], local: list[NodeLaunch]):
        self.nodes = nodes  # the whole graph: what must be connected before the run
        self.local = local  # what this host starts
        self.node: Any = None
        self.executor: Any = None
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.run_end: dict[str, Any] | None = None  # the plant's end-of-run record
        self.started = _process_start_us()  # orders launchers that start together

    def open(self, realtime: bool, prefix: str = LAUNCHER_PREFIX) -> None:
        """Create the node: graph queries, run_info, parameter client."""
        import rclpy
        from std_msgs.msg import String

        from twomass_nodes.executor import make_executor
        from twomass_nodes.qos import LATCHED_QOS

        if not rclpy.ok():
            rclpy.init(args=[])
        # Unique on the domain, a new one for each run of this process; nothing reads
        # the start order from it (that is said on topics.LAUNCH_HOSTS).
        self.node = rclpy.create_node(f"{prefix}{time.time_ns() // 1000}_{os.getpid()}")
        _OWN.add(self.node.get_fully_qualified_name())
        self.executor = make_executor()
        self.executor.add_node(self.node)
        self.node.create_subscription(String, topics.RUN_END, self._on_run_end, LATCHED_QOS)
        if realtime:
            from diagnostic_msgs.msg import DiagnosticArray

            from twomass_nodes.qos import DIAGNOSTICS_QOS

            self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                          self._on_diag, DIAGNOSTICS_QOS)

    def close(self) -> None:
        """Destroy the node and shut rclpy down."""
        import rclpy

        if self.node is not None:
            with contextlib.suppress(Exception):
                self.executor.remove_node(self.node)
                self.executor.shutdown()
            with contextlib.suppress(Exception):
                self.node.destroy_node()
        rclpy.try_shutdown()

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            # Only the periodic timing reports: an event's status (a watchdog trip, a
            # feedback fallback) carries the node's name too.
            if "ticks" in values:
                self.diagnostics[st.name] = values

    def _on_run_end(self, msg: Any) -> None:
        with contextlib.suppress(ValueError):
            d = json.loads(msg.data)
            if isinstance(d, dict):
                self.run_end = d

    def spin(self, seconds: float) -> None:
        """Serve the node for ``seconds``."""
        self.spin_until(lambda: False, seconds)

    def spin_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Serve the node until ``done()`` or ``timeout`` s; returns ``done()``."""
        from twomass_nodes.executor import spin_until

        return spin_until(self.executor, done, timeout)

    def names(self) -> list[str]:
        """Fully qualified names of the nodes up on the domain (repeats kept)."""
        return [(ns.rstrip("/") + "/" + n) if ns not in ("", "/") else "/" + n
                for n, ns in self.node.get_node_names_and_namespaces()]

    def launchers(self) -> list[str]:
        """The other coordinating launchers up on the domain (full node names)."""
        return sorted({n for n in self.names()
                       if n.rsplit("/", 1)[-1].startswith(LAUNCHER_PREFIX) and n not in _OWN})

    def others(self, earlier: Callable[[str], bool]) -> list[str]:
        """What shows that another graph runs on this domain: its launcher, nodes, topics.

        ``earlier(launcher)``: whether that launcher started before this one (of two
        launchers that start together, the later one gives way).
        """
        ours = {spec.fqn for spec in self.nodes}
        found = sorted({n for n in self.names() if n in ours} |
                       {n for n in self.launchers() if earlier(n)})
        for topic in (topics.MEASUREMENT, topics.COMMAND):
            if self.node.count_publishers(topic):
                found.append(f"a publisher of {topic}")
        return found

    def others_joining(self) -> list[str]:
        """``others`` for a host that joins a run coordinated elsewhere.

        The other hosts' nodes and the plant's topics are expected; only this host's
        own nodes (and a second controller) would be another graph's.
        """
        ours = {spec.fqn for spec in self.local}
        found = sorted({n for n in self.names() if n in ours})
        if any(s.role == "controller" for s in self.local) and \
                self.node.count_publishers(topics.COMMAND):
            found.append(f"a publisher of {topics.COMMAND}")
        return found

    def duplicates(self) -> list[str]:
        """Node names of this graph that are up more than once (a second graph's nodes)."""
        names = self.names()
        return sorted({n for n in names if names.count(n) > 1
                       and n in {spec.fqn for spec in self.nodes}})

    def missing(self) -> list[str]:
        """What is not up yet: nodes, or a node's publications and subscriptions."""
        have = set(self.names())
        out: list[str] = []
        for spec in self.nodes:
            if spec.fqn not in have:
                out.append(f"{spec.fqn} (not up)")
                continue
            ns = spec.namespace if spec.namespace not in ("",) else "/"
            try:
                pubs = {t for t, _ in self.node.get_publisher_names_and_types_by_node(
                    spec.name, ns)}
                subs = {t for t, _ in self.node.get_subscriber_names_and_types_by_node(
                    spec.name, ns)}
            except Exception:
                out.append(f"{spec.fqn} (not up)")
                continue
            need = [f"publishes {t}" for t in spec.publishes if t not in pubs]
            need += [f"subscribes {t}" for t in spec.subscribes if t not in subs]
            if need:
                out.append(f"{spec.fqn} ({', '.join(need)})")
        return out
