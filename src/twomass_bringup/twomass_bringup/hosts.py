"""The launchers of one run on several hosts: which nodes start here, and what each says.

Every launcher publishes one message, latched, on ``topics.LAUNCH_HOSTS`` and updates it
as its part of the run goes on: when it started (of two launchers that start together
on one domain, the earlier one runs its graph), the coordinator's run id, graph, mode,
run record and nodes, each joining host's readiness, and how the run ended on each
host. On the wire it is a JSON object; here it is a ``HostMessage``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from twomass_bringup import graph as graphs
from twomass_bringup.graph import NodeLaunch
from twomass_common import topics
from twomass_common.errors import ConfigError

__all__ = ["COORDINATOR", "JOINER", "JOIN_PREFIX", "HostMessage", "Hosts", "difference",
           "select_nodes"]

JOIN_PREFIX = "twomass_join_"  # node name of a launcher that joins another host's run
COORDINATOR = "coordinator"  # the launcher that starts the plant
JOINER = "joiner"  # a launcher that joins the run of a coordinator


@dataclass(frozen=True)
class HostMessage:
    """What one launcher says about its part of the run (its newest word counts)."""

    launcher: str  # its node's name
    started: int = 0  # us since the epoch when it started (0: not said)
    kind: str = ""  # COORDINATOR, JOINER, or "" (started, not yet part of a run)
    run_id: str = ""
    graph: str = ""  # coordinator: its graph, mode and run record (RunConfig.record())
    mode: str = ""
    record: dict[str, Any] = field(default_factory=dict)
    nodes: list[str] = field(default_factory=list)  # the nodes it starts
    ready: bool = False  # joiner: its nodes are connected
    end: bool = False  # its part of the run is over: how it ended
    code: int | None = None
    message: str = ""
    wall: float = 0.0  # coordinator: s from the start of the run to the plant's end

    def to_json(self) -> str:
        """The message as it goes on the wire."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> HostMessage | None:
        """A message from the wire; None for anything that is not one (unknown keys kept out)."""
        try:
            d = json.loads(text)
        except ValueError:
            return None
        if not isinstance(d, dict) or not isinstance(d.get("launcher"), str):
            return None
        kept: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name not in d:
                continue
            v = d[f.name]
            if not _fits(f.name, v):
                return None
            kept[f.name] = float(v) if f.name == "wall" else v
        return cls(**kept)


_TYPES: dict[str, tuple[type, ...]] = {
    "launcher": (str,), "started": (int,), "kind": (str,), "run_id": (str,),
    "graph": (str,), "mode": (str,), "record": (dict,), "nodes": (list,),
    "ready": (bool,), "end": (bool,), "code": (int, type(None)), "message": (str,),
    "wall": (int, float),
}


def _fits(name: str, value: Any) -> bool:
    """Whether ``value`` has the type field ``name`` takes (a bool is no number here)."""
    if isinstance(value, bool) and bool not in _TYPES[name]:
        return False
    if name == "nodes":
        return isinstance(value, list) and all(isinstance(n, str) for n in value)
    return isinstance(value, _TYPES[name])


class Hosts:
    """The launchers on the domain, and what each said on ``topics.LAUNCH_HOSTS``.

    Says this launcher's start time at once, so that another launcher looking for a
    second graph can tell which of the two started first.
    """

    def __init__(self, node: Any, started: int) -> None:
        from std_msgs.msg import String

        from twomass_nodes.qos import LATCHED_QOS

        self._string = String
        self.name = node.get_name()
        self.said: dict[str, HostMessage] = {}  # launcher node name: its newest message
        self.mine = HostMessage(launcher=self.name, started=started)
        self.pub = node.create_publisher(String, topics.LAUNCH_HOSTS, LATCHED_QOS)
        node.create_subscription(String, topics.LAUNCH_HOSTS, self._on, LATCHED_QOS)
        self.say()

    def _on(self, msg: Any) -> None:
        m = HostMessage.from_json(msg.data)
        if m is not None and m.launcher != self.name:
            self.said[m.launcher] = m

    def say(self, **fields: Any) -> None:
        """Publish this launcher's message (latched), updated with ``fields``."""
        self.mine = dataclasses.replace(self.mine, **fields)
        self.pub.publish(self._string(data=self.mine.to_json()))

    def unheard(self, launchers: Sequence[str]) -> list[str]:
        """The launchers (full node names) that have not said anything yet."""
        return [n for n in launchers if n.lstrip("/") not in self.said]

    def started_before(self, launcher: str, started: int) -> bool:
        """Whether ``launcher`` started before ``started`` us (not said: as if it had)."""
        m = self.said.get(launcher.lstrip("/"))
        return m is None or not m.started or m.started < started

    def coordinators(self, up: set[str]) -> list[HostMessage]:
        """Messages of the coordinating launchers whose node is up."""
        return [m for n, m in self.said.items() if m.kind == COORDINATOR and "/" + n in up]

    def joiners(self, run_id: str) -> dict[str, HostMessage]:
        """Messages of the launchers that joined run ``run_id``."""
        return {n: m for n, m in self.said.items() if m.kind == JOINER and m.run_id == run_id}

    def not_ready(self, up: set[str], run_id: str) -> list[str]:
        """Joining hosts that are up but whose nodes are not all connected yet."""
        out = []
        for name in sorted(up):
            short = name.lstrip("/")
            if not short.startswith(JOIN_PREFIX):
                continue
            m = self.said.get(short)
            if m is None or not m.kind:
                out.append(f"host {short} (no word from it yet)")
            elif m.run_id == run_id and not m.ready and not m.end:
                out.append(f"host {short} (connecting {', '.join(m.nodes)})")
        return out

    def wait_acked(self, timeout: float) -> None:
        """Wait until every other launcher has the last message (at most ``timeout``)."""
        from rclpy.duration import Duration

        with contextlib.suppress(Exception):
            self.pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9)))


def select_nodes(planned: list[NodeLaunch], spec: graphs.GraphSpec,
                 names: Sequence[str] | None, record: str | None) -> list[NodeLaunch]:
    """The nodes this host starts: those of ``names`` (``--nodes``), its recorder if it records.

    A name is a node of the graph as planned (``estimator_nn_ff``) or its full name; a
    shared process is started whole on one host.
    """
    if names is None:
        return list(planned)
    by_name = {p.name: p for p in planned} | {p.fqn: p for p in planned}
    want: list[NodeLaunch] = []
    recorders = {n.name for n in spec.nodes if n.role == "recorder"}
    for name in names:
        if name in by_name:
            if by_name[name] not in want:
                want.append(by_name[name])
        elif name.lstrip("/") in recorders and not record:
            raise ConfigError(f"--nodes {name}: the recorder runs on the host that records; "
                              "expected --record BAG on this host too")
        else:
            raise ConfigError(f"--nodes: {name!r} is not a node of graph {spec.name!r} for "
                              f"this run (expected some of: "
                              f"{', '.join(p.name for p in planned)})")
    for p in planned:
        if p.role == "recorder" and record and p not in want:
            want.append(p)  # --record on a host: its own recorder
    if not want:
        raise ConfigError("--nodes: expected at least one node name")
    for p in want:
        if p.process:
            rest = [q.name for q in planned if q.process == p.process and q not in want]
            if rest:
                raise ConfigError(f"--nodes: node {p.name} shares process {p.process!r} with "
                                  f"{', '.join(rest)}; expected all of them on one host")
    return [p for p in planned if p in want]


def difference(there: Any, here: Any, path: str = "") -> str:
    """The first value that differs between two JSON records, as ``path: A there, B here``."""
    if isinstance(there, dict) and isinstance(here, dict):
        for k in sorted(set(there) | set(here)):
            d = difference(there.get(k), here.get(k), f"{path}.{k}" if path else str(k))
            if d:
                return d
        return ""
    if there != here:
        return f"{path}: {json.dumps(there)} there, {json.dumps(here)} here"
    return ""
