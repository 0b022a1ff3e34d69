"""The viewer's control desk: the operating parts wired together for one server.

``ViewerNode`` forwards the topics; everything a client may change goes through here:
the capabilities and services the server offers, its listener, the two workers (one
for parameters and the timeline, quick; one for the estimator verbs, which may take
seconds), and what the viewer's node must follow for them (``/parameter_events``, the
player's state, the run's nodes and graph).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import foxglove
from rcl_interfaces.msg import ParameterEvent
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events
from std_msgs.msg import String

from twomass_common import topics
from twomass_common.errors import ConfigError
from twomass_nodes.operate import graph as opgraph
from twomass_nodes.operate.access import Access
from twomass_nodes.operate.listener import Listener, StatusSink
from twomass_nodes.operate.params import ParameterBridge
from twomass_nodes.operate.playback import PLAYER_STATE, Playback
from twomass_nodes.operate.publish import SetpointPublisher
from twomass_nodes.operate.services import make_services
from twomass_nodes.operate.worker import RosWorker
from twomass_nodes.qos import LATCHED_QOS, SAMPLE_QOS

__all__ = ["NOT_THE_RUN", "ControlDesk", "not_the_run"]

# Node names that are not the run's: the viewer's own, the CLI's short-lived ones.
NOT_THE_RUN = ("/twomass_viewer", "/twomass_cli_")


def not_the_run(fqn: str) -> bool:
    """Whether node ``fqn`` is the viewer's own or a CLI's."""
    return fqn.startswith(NOT_THE_RUN)


def _fqn(name: str, ns: str) -> str:
    return f"{ns.rstrip('/')}/{name}" if ns not in ("", "/") else f"/{name}"


class ControlDesk:
    """What a client may operate, for the viewer node ``node``."""

    def __init__(self, node: Node, access: Access, *, allow_publish: bool,
                 playback: tuple[int, int] | None, stamp: Callable[[], int]) -> None:
        """``playback``: the played bag's (start, end) [ns], or None (live); ``stamp``
        gives the newest sample time the viewer has seen (for a client's setpoint)."""
        self.node, self.access = node, access
        self.server: Any = None
        self.mode: str | None = None  # the run's (lockstep, realtime), from run_info
        self.status = StatusSink(lambda: self.server)
        name = node.get_name()
        self._params_worker = RosWorker(f"{name}_params", node.context)
        self._verbs_worker = RosWorker(f"{name}_verbs", node.context, depth=4)
        self.params = ParameterBridge(self._params_worker, access, self.status,
                                      self._publish_parameters)
        self.publisher: SetpointPublisher | None = None
        if allow_publish and access.control:
            self.publisher = SetpointPublisher(self._publish_reference, access, self.status,
                                               mode=lambda: self.mode, stamp=stamp,
                                               leave_scenario=self._leave_scenario)
        self._reference_pub: Any = None
        self.span = playback
        self.playback = (Playback(self._params_worker, access, lambda: self.server,
                                  self.status) if playback is not None else None)
        self._graph_wanted = False
        self._graph_key: opgraph.GraphKey | None = None
        self.listener = Listener(self.status, access, params=self.params,
                                 publisher=self.publisher, playback=self.playback,
                                 graph_wanted=self._want_graph)
        self.services = make_services(self._verbs_worker, access, self.status)
        # Changes made anywhere (twomass use, param set) reach subscribed clients at once.
        node.create_subscription(ParameterEvent, "/parameter_events",
                                 self._guarded(self.params.on_event),
                                 qos_profile_parameter_events)
        if self.playback is not None:
            pb = self.playback
            node.create_subscription(String, PLAYER_STATE,
                                     self._guarded(lambda m: pb.on_state(m.data)),
                                     LATCHED_QOS)

    def _guarded(self, fn: Callable[[Any], None]) -> Callable[[Any], None]:
        """A callback of the viewer's executor: a fault of ours is a status, and the
        viewer goes on forwarding (an exception would end its spin)."""
        def run(msg: Any) -> None:
            try:
                fn(msg)
            except Exception as exc:
                self.status(f"internal error: {type(exc).__name__}: {exc}",
                            foxglove.websocket.StatusLevel.Error)
        return run

    @property
    def capabilities(self) -> list[Any]:
        """What the server offers its clients."""
        caps = [foxglove.Capability.Parameters, foxglove.Capability.Services,
                foxglove.Capability.ConnectionGraph]
        if self.publisher is not None:
            caps.append(foxglove.Capability.ClientPublish)
        if self.playback is not None:
            caps.append(foxglove.Capability.Time)  # the timeline: PlaybackControl, by span
        return caps

    def look(self) -> None:
        """Each discovery (main thread): follow the run's nodes and, if wanted, its graph."""
        node = self.node
        self.params.follow(f for f in (_fqn(n, ns) for n, ns in
                                       node.get_node_names_and_namespaces())
                           if not not_the_run(f))
        if self._graph_wanted and self.server is not None:
            key = opgraph.graph_key(node, not_the_run)
            if key != self._graph_key:
                self._graph_key = key
                self.server.publish_connection_graph(opgraph.connection_graph(key))

    def close(self) -> None:
        """End the workers (after the job under way)."""
        self._params_worker.close()
        self._verbs_worker.close()

    # -- callbacks --------------------------------------------------------------------

    def _publish_parameters(self, params: list[foxglove.Parameter]) -> None:
        if self.server is not None and params:
            self.server.publish_parameter_values(params)

    def _want_graph(self, wanted: bool) -> None:
        """A client follows the graph (or none does any more): sent at the next look."""
        self._graph_wanted = wanted
        self._graph_key = None

    def _publish_reference(self, raw: bytes) -> None:
        """A client's setpoint (an SDK thread): CDR on /twomass/reference."""
        if self._reference_pub is None:
            from sensor_msgs.msg import JointState

            self._reference_pub = self.node.create_publisher(JointState, topics.REFERENCE,
                                                             SAMPLE_QOS)
        self._reference_pub.publish(raw)

    def _leave_scenario(self) -> None:
        """The reference node stops publishing the scenario's w_ref (a manual setpoint)."""
        from twomass_nodes.paramclient import set_parameter

        def job(node: Node, ex: Executor) -> None:
            try:
                set_parameter(node, ex, "/reference", "follow_scenario", "false")
            except ConfigError as exc:
                self.status(f"the reference node keeps its scenario: {exc}",
                            foxglove.websocket.StatusLevel.Warning)

        self._params_worker.submit(job)
