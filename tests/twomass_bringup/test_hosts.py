"""The multi-host part of the launcher without DDS: which nodes start here, what hosts say."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import pytest

from twomass_bringup.graph import NodeLaunch, load_graph, plan
from twomass_bringup.hosts import (
    COORDINATOR,
    JOIN_PREFIX,
    JOINER,
    HostMessage,
    Hosts,
    difference,
    select_nodes,
)
from twomass_common import topics
from twomass_common.errors import ConfigError
from twomass_sim.runconfig import resolve


def _planned(graph: str = "default", record: str | None = "/tmp/x.bag"
             ) -> tuple[list[NodeLaunch], Any]:
    cfg = resolve(scenario="step", feedback="nn_ff", estimators=("nn_ff", "kalman"))
    spec = load_graph(graph)
    return plan(spec, cfg, scenario="step", record=record), spec


def test_select_without_names_is_the_whole_graph() -> None:
    """No ``--nodes``: every planned node starts here."""
    planned, spec = _planned()
    assert select_nodes(planned, spec, None, "/tmp/x.bag") == planned


def test_select_by_name_and_full_name_in_graph_order_with_own_recorder() -> None:
    """Short and full names, repeats once, in the graph's order; ``--record`` adds the recorder."""
    planned, spec = _planned()
    got = select_nodes(planned, spec, ["estimator_kalman", "/controller", "controller"],
                       "/tmp/x.bag")
    assert [p.name for p in got] == ["controller", "estimator_kalman", "recorder"]
    planned, spec = _planned(record=None)
    assert [p.name for p in select_nodes(planned, spec, ["plant"], None)] == ["plant"]


@pytest.mark.parametrize(("names", "record", "match"), [
    (["recorder"], None, r"--nodes recorder: the recorder runs on the host that records"),
    (["nosuch"], None, r"'nosuch' is not a node of graph 'default'.*plant, reference"),
    ([], None, r"expected at least one node name"),
])
def test_select_refuses_with_one_line(names: list[str], record: str | None,
                                      match: str) -> None:
    """A recorder without ``--record``, an unknown name, no name: each a ConfigError."""
    planned, spec = _planned(record=record)
    with pytest.raises(ConfigError, match=match):
        select_nodes(planned, spec, names, record)


def test_select_keeps_a_shared_process_on_one_host() -> None:
    """Part of a shared process is refused, naming the nodes it shares it with."""
    planned, spec = _planned("fast")
    with pytest.raises(ConfigError, match=r"node plant shares process 'loop' with "
                                          r"reference, controller, estimator_nn_ff"):
        select_nodes(planned, spec, ["plant"], "/tmp/x.bag")
    whole = ["plant", "reference", "controller", "estimator_nn_ff"]
    assert [p.name for p in select_nodes(planned, spec, whole, None)] == whole


def test_difference_names_the_first_differing_path() -> None:
    """Equal records: ""; else the first differing key path (sorted), both values as JSON."""
    a = {"graph": "default", "record": {"controller": {"w0": 40.0, "xi": 1.0}}}
    assert difference(a, json.loads(json.dumps(a))) == ""
    b = {"graph": "default", "record": {"controller": {"w0": 45.0, "xi": 2.0}}}
    assert difference(a, b) == "record.controller.w0: 40.0 there, 45.0 here"
    assert difference({"mode": "lockstep"}, {"mode": "lockstep", "x": [1]}) == \
        "x: null there, [1] here"
    assert difference({"a": 1}, {"a": "1"}) == 'a: 1 there, "1" here'


def test_host_message_round_trip() -> None:
    """Every field survives the wire, which is one sorted JSON object."""
    m = HostMessage(launcher="twomass_launch_1_2", started=17, kind=COORDINATOR, run_id="run_a",
                    graph="fast", mode="lockstep", record={"seed": 3, "plant": {"Ts": 0.001}},
                    nodes=["/plant"], ready=True, end=True, code=1, message="x", wall=2.5)
    text = m.to_json()
    d = json.loads(text)
    assert list(d) == sorted(d) and d["launcher"] == m.launcher and d["wall"] == 2.5
    assert HostMessage.from_json(text) == m
    assert HostMessage.from_json(HostMessage(launcher="a").to_json()) == HostMessage("a")


@pytest.mark.parametrize("text", [
    "not json", "[1]", '{"kind": "joiner"}', '{"launcher": 3}',
    '{"launcher": "a", "started": "1"}', '{"launcher": "a", "code": true}',
    '{"launcher": "a", "nodes": [1]}', '{"launcher": "a", "ready": 1}',
])
def test_host_message_refuses_what_is_not_one(text: str) -> None:
    """Anything that is not a JSON object with the fields' types is no message."""
    assert HostMessage.from_json(text) is None


def test_host_message_from_older_or_newer_launchers() -> None:
    """Missing fields take their defaults, unknown ones are left out, a whole wall is a float."""
    m = HostMessage.from_json('{"launcher": "a", "kind": "joiner", "wall": 2, "extra": 1}')
    assert m == HostMessage(launcher="a", kind=JOINER, wall=2.0)
    assert m is not None and isinstance(m.wall, float)


@dataclass
class _Msg:
    data: str


@dataclass
class _Pub:
    sent: list[str] = field(default_factory=list)

    def publish(self, msg: Any) -> None:
        self.sent.append(msg.data)


class _Node:
    """Just what ``Hosts`` asks of a node."""

    def __init__(self, name: str) -> None:
        self.name, self.pub, self.subs = name, _Pub(), []

    def get_name(self) -> str:
        return self.name

    def create_publisher(self, _type: Any, topic: str, _qos: Any) -> _Pub:
        assert topic == topics.LAUNCH_HOSTS
        return self.pub

    def create_subscription(self, _type: Any, topic: str, cb: Any, _qos: Any) -> None:
        assert topic == topics.LAUNCH_HOSTS
        self.subs.append(cb)


def _hosts(name: str = "twomass_launch_me", started: int = 100) -> tuple[Hosts, _Node]:
    node = _Node(name)
    return Hosts(node, started), node


def test_hosts_say_their_start_at_once_and_keep_what_they_said() -> None:
    """The first message is the start time; later ones add to it."""
    hosts, node = _hosts()
    assert [HostMessage.from_json(t) for t in node.pub.sent] == \
        [HostMessage("twomass_launch_me", started=100)]
    hosts.say(kind=COORDINATOR, run_id="run_a")
    hosts.say(end=True, code=0)
    last = HostMessage.from_json(node.pub.sent[-1])
    assert last == HostMessage("twomass_launch_me", 100, COORDINATOR, "run_a", end=True, code=0)


def test_hosts_start_order_from_what_the_launchers_said() -> None:
    """Earlier: said an earlier start, or said nothing; its own messages are not heard."""
    hosts, node = _hosts()
    (on,) = node.subs
    on(_Msg(HostMessage("twomass_launch_early", started=99).to_json()))
    on(_Msg(HostMessage("twomass_launch_late", started=101).to_json()))
    on(_Msg(HostMessage("twomass_launch_me", started=1).to_json()))  # its own echo
    on(_Msg("garbage"))
    assert hosts.started_before("/twomass_launch_early", 100)
    assert not hosts.started_before("/twomass_launch_late", 100)
    assert hosts.started_before("/twomass_launch_silent", 100)
    assert hosts.unheard(["/twomass_launch_early", "/twomass_launch_silent",
                          "/twomass_launch_me"]) == ["/twomass_launch_silent",
                                                     "/twomass_launch_me"]


def test_hosts_coordinators_joiners_and_readiness() -> None:
    """Coordinators whose node is up; joiners of this run; joiners not ready yet."""
    hosts, node = _hosts()
    (on,) = node.subs
    j = JOIN_PREFIX
    on(_Msg(HostMessage("twomass_launch_c", kind=COORDINATOR, run_id="r").to_json()))
    on(_Msg(HostMessage(f"{j}a", kind=JOINER, run_id="r", nodes=["/controller"]).to_json()))
    on(_Msg(HostMessage(f"{j}b", kind=JOINER, run_id="r", ready=True).to_json()))
    on(_Msg(HostMessage(f"{j}c", kind=JOINER, run_id="other").to_json()))
    on(_Msg(HostMessage(f"{j}d", started=5).to_json()))  # started, not yet joined
    assert [m.launcher for m in hosts.coordinators({"/twomass_launch_c"})] == \
        ["twomass_launch_c"]
    assert hosts.coordinators({"/plant"}) == []
    assert sorted(hosts.joiners("r")) == [f"{j}a", f"{j}b"]
    up = {f"/{j}{x}" for x in "abcde"} | {"/plant"}
    assert hosts.not_ready(up, "r") == [f"host {j}a (connecting /controller)",
                                        f"host {j}d (no word from it yet)",
                                        f"host {j}e (no word from it yet)"]
