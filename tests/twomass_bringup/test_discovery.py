"""The launcher's view of the domain, from a stand-in node: another graph, what is missing."""

from __future__ import annotations

import time
from typing import Any

from twomass_bringup import discovery
from twomass_bringup.discovery import Discovery
from twomass_bringup.graph import NodeLaunch
from twomass_common import topics


def _node(name: str, role: str, pubs: list[str], subs: list[str]) -> NodeLaunch:
    return NodeLaunch(name, "", role, f"twomass-{role}", {}, {}, (), pubs, subs)


GRAPH = [_node("plant", "plant", [topics.MEASUREMENT], [topics.COMMAND]),
         _node("controller", "controller", [topics.COMMAND], [topics.MEASUREMENT])]


class _Ros:
    """The graph queries of an rclpy node, answered from fixed tables."""

    def __init__(self, names: list[str], pubs: dict[str, list[str]] | None = None,
                 subs: dict[str, list[str]] | None = None,
                 publishers: dict[str, int] | None = None) -> None:
        self.names, self.pubs, self.subs = names, pubs or {}, subs or {}
        self.publishers = publishers or {}

    def get_node_names_and_namespaces(self) -> list[tuple[str, str]]:
        return [(n.rsplit("/", 1)[-1], n.rsplit("/", 1)[0] or "/") for n in self.names]

    def count_publishers(self, topic: str) -> int:
        return self.publishers.get(topic, 0)

    def get_publisher_names_and_types_by_node(self, name: str, ns: str) -> list[Any]:
        return [(t, ["x"]) for t in self.pubs.get(name, [])]

    def get_subscriber_names_and_types_by_node(self, name: str, ns: str) -> list[Any]:
        return [(t, ["x"]) for t in self.subs.get(name, [])]


def _discovery(ros: _Ros, local: list[NodeLaunch] | None = None) -> Discovery:
    d = Discovery(GRAPH, GRAPH if local is None else local)
    d.node = ros
    return d


def test_started_is_this_process_start() -> None:
    """The start stamp is the process's start: before now, the same for every run."""
    a, b = Discovery(GRAPH, GRAPH), Discovery(GRAPH, GRAPH)
    assert a.started == b.started <= time.time_ns() // 1000


def test_others_on_a_free_domain_and_the_launchers_of_this_process(monkeypatch: Any) -> None:
    """Nothing up, or only launchers of this process (earlier runs): no other graph."""
    monkeypatch.setattr(discovery, "_OWN", {"/twomass_launch_1_5"})
    d = _discovery(_Ros(["/twomass_launch_1_5", "/viewer"]))
    assert d.launchers() == []
    assert d.others(lambda name: True) == []


def test_others_names_an_earlier_launcher_its_nodes_and_topics() -> None:
    """An earlier launcher, a node of this graph, a publisher of the measurement: found."""
    ros = _Ros(["/twomass_launch_a", "/twomass_launch_b", "/ns/twomass_launch_c", "/plant"],
               publishers={topics.MEASUREMENT: 1})
    d = _discovery(ros)
    assert d.launchers() == ["/ns/twomass_launch_c", "/twomass_launch_a", "/twomass_launch_b"]
    earlier = {"/twomass_launch_a"}
    assert d.others(lambda name: name in earlier) == [
        "/plant", "/twomass_launch_a", f"a publisher of {topics.MEASUREMENT}"]


def test_others_joining_sees_only_this_hosts_nodes_and_a_second_controller() -> None:
    """Joining: the plant's topics and other hosts' nodes are expected; a command is not."""
    ros = _Ros(["/twomass_launch_a", "/plant", "/controller"],
               publishers={topics.MEASUREMENT: 1, topics.COMMAND: 1})
    d = _discovery(ros, local=[GRAPH[1]])
    assert d.others_joining() == ["/controller", f"a publisher of {topics.COMMAND}"]


def test_missing_and_duplicates() -> None:
    """Not up, a publication or subscription not there yet; names up twice."""
    ros = _Ros(["/plant", "/plant", "/controller"],
               pubs={"plant": [topics.MEASUREMENT], "controller": []},
               subs={"plant": [topics.COMMAND], "controller": [topics.MEASUREMENT]})
    d = _discovery(ros)
    assert d.missing() == [f"/controller (publishes {topics.COMMAND})"]
    assert d.duplicates() == ["/plant"]
    assert _discovery(_Ros([])).missing() == ["/plant (not up)", "/controller (not up)"]
