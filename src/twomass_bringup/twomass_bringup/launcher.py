"""The launcher: every node of a graph as its own process, one run from start to end.

A graph file may put several nodes into one shared process (``process: NAME``, run by
``twomass-nodes``); such a process counts as all of its nodes: it is named with them,
and it holds the plant, its exit 0 ends the run.

Sequence: start the processes; wait until every node is up and has published and
subscribed what its role needs (so no first sample is lost); publish the run record
latched on /twomass/run_info; set the plant's ``running`` parameter; watch the
processes until the plant ends the run; stop the rest (the recorder last, so it keeps
everything). A node that dies stops the run, and the result names it.

Several hosts (``nodes``): each host starts only its own nodes of the same graph. The
host that starts the plant coordinates: it publishes its run record on
``/twomass/launch/hosts`` first, waits until the whole graph is connected and every
joining host says it is ready, then publishes /twomass/run_info and starts the plant.
A host without the plant joins: it waits for a coordinator, checks that both run the
same configuration, takes the coordinator's run id (for its recorder), starts its
nodes, says when they are connected, and ends when the coordinator says the run ended
(or its launcher disappears). Each host keeps its own logs and exit code.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml

from twomass_bringup import graph as graphs
from twomass_bringup.graph import NodeLaunch
from twomass_common import topics
from twomass_common.errors import ConfigError
from twomass_common.scenarios import BUILTIN
from twomass_sim.runconfig import RunConfig

__all__ = ["LaunchResult", "run_graph"]

READY_TIMEOUT = 60.0  # s for every process to start and connect (imports, DDS discovery)
STOP_TIMEOUT = 10.0  # s a node has to exit after SIGINT before it is killed
RECORDER_DRAIN = 0.5  # s between the last node's exit and stopping the recorder
SETTLE = 0.3  # s between "every endpoint visible" and the first sample: DDS matching
# s to look for another graph on the domain before starting: loopback discovery
# announces a participant within a few tens of ms, so this is ample; over a network
# (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET or SYSTEM_DEFAULT) a busy host may take longer.
OTHERS_WAIT = 0.5
OTHERS_WAIT_NETWORK = 2.0
LAUNCHER_PREFIX = "twomass_launch_"  # a launcher that starts a plant (coordinates a run)
JOIN_PREFIX = "twomass_join_"  # a launcher that joins another host's run
# Latched, one message per launcher of a split run: the coordinator's run record and
# run id, each joiner's readiness, and how the run ended on each host.
HOSTS_TOPIC = "/twomass/launch/hosts"
REMOTE_CHECK = 1.0  # s between two looks whether the other hosts' nodes are still up
END_ACK = 3.0  # s the coordinator waits for the joiners to acknowledge the end of the run
# Environment of the sample node processes: SCHED_FIFO priority and CPUs (see
# twomass_nodes.sample_node.realtime_setup).
ENV_PRIORITY = "TWOMASS_RT_PRIORITY"
ENV_CPUS = "TWOMASS_CPUS"
SAMPLE_ROLES = ("plant", "reference", "controller", "estimator")


@dataclass
class LaunchResult:
    """How a launched run ended."""

    code: int  # 0: run complete (or stopped by Ctrl-C with keep_running); 1: it failed
    samples: int  # samples of the scenario
    wall: float  # s from the start of the run to the plant's end
    message: str = ""
    failed: str = ""  # node that died (a shared process: its nodes, ", "), "" if none
    diagnostics: dict[str, dict[str, str]] = field(default_factory=dict)
    logs: Path | None = None
    pids: dict[str, int] = field(default_factory=dict)

    @property
    def rtf(self) -> float:
        """Real-time factor: simulated time over wall-clock time."""
        return self.samples_time / self.wall if self.wall > 0 else 0.0

    samples_time: float = 0.0  # s of simulated time


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the launcher goes away, however it ends (Linux)."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


@dataclass
class _Proc:
    spec: NodeLaunch  # its node; a shared process: its plant, if any, else its first node
    popen: subprocess.Popen[bytes]
    log: Path
    members: list[NodeLaunch] = field(default_factory=list)  # a shared process: its nodes
    argv: list[str] = field(default_factory=list)
    respawns: int = 0

    @property
    def required(self) -> bool:
        """Whether its death ends the run (a shared process: if any of its nodes is)."""
        return any(m.required for m in self.members or [self.spec])

    @property
    def fqns(self) -> list[str]:
        """The nodes this process runs."""
        return [m.fqn for m in self.members] or [self.spec.fqn]

    @property
    def label(self) -> str:
        """How messages name it: ``node /plant`` or ``process fast (nodes /plant, ...)``."""
        if not self.members:
            return f"node {self.spec.fqn}"
        return f"process {self.spec.process} (nodes {', '.join(self.fqns)})"

    def tail(self, n: int = 3) -> str:
        """The last ``n`` non-empty lines of the node's output."""
        try:
            lines = [ln for ln in self.log.read_text(errors="replace").splitlines()
                     if ln.strip()]
        except OSError:
            return ""
        return " | ".join(lines[-n:])


def _exit_text(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _scenario_for_nodes(cfg: RunConfig, scenario: str, run_dir: Path) -> str:
    """A built-in name as is; anything else as the resolved scenario written to a file."""
    if scenario in BUILTIN:
        return scenario
    path = run_dir / "scenario.yaml"
    path.write_text(yaml.safe_dump(cfg.scenario.to_dict(), sort_keys=False))
    return str(path)


class _Graph:
    """The running processes and the launcher's own node that watches them."""

    def __init__(self, nodes: list[NodeLaunch], run_dir: Path, say: Callable[[str], None],
                 local: list[NodeLaunch] | None = None,
                 env: dict[str, dict[str, str]] | None = None):
        self.nodes = nodes  # the whole graph: what must be connected before the run
        self.local = nodes if local is None else local  # what this host starts
        self.env = env or {}  # extra environment of a process, by its (main) node's fqn
        self.run_dir = run_dir
        self.say = say
        self.procs: list[_Proc] = []
        self.node: Any = None
        self.executor: Any = None
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.started = time.time_ns() // 1000  # us: orders launchers that start together
        self.gone: list[_Proc] = []  # processes not required that died during the run

    # -- processes --------------------------------------------------------------------

    def start(self) -> None:
        """Start every node process (own session: the launcher decides the stop order).

        The nodes of a shared process start together, where its first node is listed.
        """
        bin_dir = Path(sys.executable).parent
        pfiles: dict[str, Path] = {}
        for spec in self.local:
            pfile = pfiles[spec.fqn] = self.run_dir / f"{spec.name}.params.yaml"
            pfile.write_text(yaml.safe_dump({"/**": {"ros__parameters": spec.parameters}},
                                            sort_keys=False))
        started: set[str] = set()
        for spec in self.local:
            if not spec.process:
                argv = spec.argv(pfiles[spec.fqn], bin_dir)
                p = self._popen(argv, self.run_dir / f"{spec.name}.log", spec, [],
                                f"node {spec.fqn}")
                self.say(f"started {spec.fqn} ({Path(argv[0]).name}, pid {p.popen.pid})")
            elif spec.process not in started:
                started.add(spec.process)
                members = [m for m in self.local if m.process == spec.process]
                argv = [str(bin_dir / "twomass-nodes")]
                for m in members:
                    argv += ["--node", Path(m.executable).name, *m.ros_args(pfiles[m.fqn])]
                main = next((m for m in members if m.role == "plant"), members[0])
                p = self._popen(argv, self.run_dir / f"process_{spec.process}.log", main,
                                members, f"process {spec.process}")
                self.say(f"started {', '.join(p.fqns)} (process {spec.process}, "
                         f"twomass-nodes, pid {p.popen.pid})")

    def _popen(self, argv: list[str], log: Path, spec: NodeLaunch,
               members: list[NodeLaunch], what: str) -> _Proc:
        """Start one process with its output in ``log``; ``what`` names it on failure."""
        fh: IO[bytes] = open(log, "wb")  # noqa: SIM115  (the child keeps it)
        extra = self.env.get(spec.fqn)
        try:
            popen = subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=_die_with_parent,
                                     env={**os.environ, **extra} if extra else None)
        except OSError as exc:
            raise ConfigError(f"{what}: cannot start {argv[0]!r} ({exc.strerror})") from None
        finally:
            fh.close()
        proc = _Proc(spec, popen, log, members, list(argv))
        self.procs.append(proc)
        return proc

    def respawn(self, p: _Proc) -> _Proc:
        """Start a dead process again with the same command line (its log continues)."""
        self.procs.remove(p)
        new = self._popen(p.argv, p.log.with_suffix(f".{p.respawns + 1}.log"), p.spec,
                          p.members, p.label)
        new.respawns = p.respawns + 1
        return new

    def dead(self, allow: str = "") -> _Proc | None:
        """The first process that has exited (other than the one named ``allow``)."""
        for p in self.procs:
            if allow not in p.fqns and p.popen.poll() is not None:
                return p
        return None

    def lost(self) -> list[_Proc]:
        """Processes not required by the run that have exited."""
        return [p for p in self.procs if not p.required and p.popen.poll() is not None]

    def proc(self, role: str) -> _Proc:
        """The (first) process of a role."""
        return next(p for p in self.procs
                    if any(m.role == role for m in p.members or [p.spec]))

    def stop(self) -> list[str]:
        """SIGINT every node still running, the recorder last; kill what does not exit."""
        late: list[str] = []
        groups = [[p for p in self.procs if p.spec.role != "recorder"],
                  [p for p in self.procs if p.spec.role == "recorder"]]
        for i, group in enumerate(groups):
            if i and group:
                # The others waited for the recorder to acknowledge their last samples;
                # give it a moment to take them from its queue before it closes the bag.
                time.sleep(RECORDER_DRAIN)
            for p in group:
                if p.popen.poll() is None:
                    p.popen.send_signal(signal.SIGINT)
            end = time.monotonic() + STOP_TIMEOUT
            for p in group:
                try:
                    p.popen.wait(timeout=max(end - time.monotonic(), 0.1))
                except subprocess.TimeoutExpired:
                    p.popen.kill()
                    p.popen.wait()
                    late.append(p.spec.fqn)
        return late

    # -- the launcher's node ----------------------------------------------------------

    def open_node(self, realtime: bool, prefix: str = LAUNCHER_PREFIX) -> None:
        """The launcher's own node: graph queries, run_info, parameter client."""
        import rclpy

        from twomass_nodes.executor import make_executor

        if not rclpy.ok():
            rclpy.init(args=[])
        self.node = rclpy.create_node(f"{prefix}{self.started}_{os.getpid()}")
        self.executor = make_executor()
        self.executor.add_node(self.node)
        if realtime:
            from diagnostic_msgs.msg import DiagnosticArray

            from twomass_nodes.qos import DIAGNOSTICS_QOS

            self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag,
                                          DIAGNOSTICS_QOS)

    def close_node(self) -> None:
        """Destroy the launcher's node and shut rclpy down."""
        import rclpy

        if self.node is not None:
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

    def names(self) -> list[str]:
        """Fully qualified names of the nodes up on the domain (repeats kept)."""
        return [(ns.rstrip("/") + "/" + n) if ns not in ("", "/") else "/" + n
                for n, ns in self.node.get_node_names_and_namespaces()]

    def spin(self, seconds: float) -> None:
        """Serve the launcher's node for ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(left, 0.1))

    def others(self, joining: bool = False) -> list[str]:
        """What shows that another graph runs on this domain: its launcher, nodes, topics.

        ``joining``: this host joins a run coordinated elsewhere, so the other hosts'
        nodes and the plant's topics are expected; only this host's own nodes (and a
        second controller) would be another graph's.
        """
        names = self.names()
        if joining:
            ours = {spec.fqn for spec in self.local}
            found = sorted({n for n in names if n in ours})
            if any(s.role == "controller" for s in self.local) and \
                    self.node.count_publishers(topics.COMMAND):
                found.append(f"a publisher of {topics.COMMAND}")
            return found
        ours = {spec.fqn for spec in self.nodes}
        # Of two launchers that start together, the later one gives way.
        found = sorted({n for n in names if n in ours or _started_before(n, self.started)})
        for topic in (topics.MEASUREMENT, topics.COMMAND):
            if self.node.count_publishers(topic):
                found.append(f"a publisher of {topic}")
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


class _Hosts:
    """The launchers of one run on several hosts, and what each said on HOSTS_TOPIC."""

    def __init__(self, g: _Graph) -> None:
        from std_msgs.msg import String

        from twomass_nodes.qos import LATCHED_QOS

        self._string = String
        self.name = g.node.get_name()
        self.said: dict[str, dict[str, Any]] = {}  # launcher node name: its newest message
        self.mine: dict[str, Any] = {"launcher": self.name}
        self.pub = g.node.create_publisher(String, HOSTS_TOPIC, LATCHED_QOS)
        g.node.create_subscription(String, HOSTS_TOPIC, self._on, LATCHED_QOS)

    def _on(self, msg: Any) -> None:
        try:
            d = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(d, dict) and isinstance(d.get("launcher"), str) \
                and d["launcher"] != self.name:
            self.said[d["launcher"]] = d

    def say(self, **fields: Any) -> None:
        """Publish this launcher's message (latched), updated with ``fields``."""
        self.mine.update(fields)
        self.pub.publish(self._string(data=json.dumps(self.mine, sort_keys=True)))

    def coordinators(self, up: set[str]) -> list[dict[str, Any]]:
        """Messages of the coordinating launchers whose node is up."""
        return [d for n, d in self.said.items()
                if d.get("kind") == "coordinator" and "/" + n in up]

    def joiners(self, run_id: str) -> dict[str, dict[str, Any]]:
        """Messages of the launchers that joined run ``run_id``."""
        return {n: d for n, d in self.said.items()
                if d.get("kind") == "joiner" and d.get("run_id") == run_id}

    def not_ready(self, up: set[str], run_id: str) -> list[str]:
        """Joining hosts that are up but whose nodes are not all connected yet."""
        out = []
        for name in sorted(up):
            short = name.lstrip("/")
            if not short.startswith(JOIN_PREFIX):
                continue
            d = self.said.get(short)
            if d is None:
                out.append(f"host {short} (no word from it yet)")
            elif d.get("run_id") == run_id and not d.get("ready") and not d.get("end"):
                out.append(f"host {short} (connecting {', '.join(d.get('nodes', []))})")
        return out

    def wait_acked(self, timeout: float) -> None:
        """Wait until every other launcher has the last message (at most ``timeout``)."""
        from rclpy.duration import Duration

        with contextlib.suppress(Exception):
            self.pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9)))


_RUN_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")


def _select(planned: list[NodeLaunch], spec: graphs.GraphSpec, names: Sequence[str] | None,
            record: str | None) -> list[NodeLaunch]:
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


def _cpu_plan(local: list[NodeLaunch], cpus: str | None,
              say: Callable[[str], None]) -> dict[str, set[int]]:
    """CPUs of each sample node: ``auto`` (plant and reference on the first, the rest on
    the second), ``none``, or ``NAME=CPU,...`` with a node name or role as NAME."""
    if not cpus or cpus == "none":
        return {}
    have = sorted(os.sched_getaffinity(0))
    sample = [p for p in local if p.role in SAMPLE_ROLES]
    if cpus == "auto":
        if len(have) < 2:
            say(f"CPU pinning not applied: this process may use CPU {have[0]} only")
            return {}
        return {p.fqn: {have[0] if p.role in ("plant", "reference") else have[1]}
                for p in sample}
    rules: dict[str, int] = {}
    for item in cpus.split(","):
        key, sep, val = item.strip().partition("=")
        if not sep or not key or not val.strip().isdigit():
            raise ConfigError(f"--cpus {cpus!r}: expected auto, none or NAME=CPU,... (NAME a "
                              "node name or a role, CPU a number)")
        cpu = int(val)
        if cpu not in have:
            raise ConfigError(f"--cpus {item.strip()}: CPU {cpu} is not available here "
                              f"(expected one of: {', '.join(map(str, have))})")
        rules[key.strip()] = cpu
    known = {p.name for p in local} | {p.role for p in local}
    for key in rules:
        if key not in known:
            raise ConfigError(f"--cpus {key}=...: no node or role {key!r} on this host "
                              f"(expected one of: {', '.join(sorted(known))})")
    return {p.fqn: {rules.get(p.name, rules.get(p.role, -1))} for p in local
            if p.name in rules or p.role in rules}


def _rt_refusal(priority: int) -> str:
    """Why SCHED_FIFO at ``priority`` is not possible here; "" if it is."""
    lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not lo <= priority <= hi:
        raise ConfigError(f"--realtime-priority {priority}: expected {lo} to {hi} "
                          "(SCHED_FIFO), or 0 for normal scheduling")
    try:
        # Tried on this thread and undone at once: the same permission the nodes need.
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        os.sched_setscheduler(0, before[0], before[1])
    except OSError as exc:
        return exc.strerror or str(exc)
    return ""


def _sched_env(local: list[NodeLaunch], priority: int, cpus: str | None,
               say: Callable[[str], None]) -> dict[str, dict[str, str]]:
    """Environment that sets each sample node's priority and CPUs at its start."""
    plan = _cpu_plan(local, cpus, say)
    if priority:
        why = _rt_refusal(priority)
        if why:
            say(f"real-time priority {priority} not permitted here ({why}); the nodes run "
                "with normal scheduling")
            priority = 0
    env: dict[str, dict[str, str]] = {}
    for p in local:
        e: dict[str, str] = {}
        if priority and p.role in SAMPLE_ROLES:
            e[ENV_PRIORITY] = str(priority)
        if p.fqn in plan:
            e[ENV_CPUS] = ",".join(map(str, sorted(plan[p.fqn])))
        if e:
            env[p.fqn] = e
    if priority or plan:
        pins = ", ".join(f"{p.name} on CPU {env[p.fqn][ENV_CPUS]}" for p in local
                         if ENV_CPUS in env.get(p.fqn, {}))
        say(f"sample nodes: {f'SCHED_FIFO priority {priority}' if priority else 'normal'}"
            f" scheduling{'; ' + pins if pins else ''}")
    return env


def _difference(there: Any, here: Any, path: str = "") -> str:
    """The first value that differs between two JSON records, as ``path: A there, B here``."""
    if isinstance(there, dict) and isinstance(here, dict):
        for k in sorted(set(there) | set(here)):
            d = _difference(there.get(k), here.get(k), f"{path}.{k}" if path else str(k))
            if d:
                return d
        return ""
    if there != here:
        return f"{path}: {json.dumps(there)} there, {json.dumps(here)} here"
    return ""


def run_graph(cfg: RunConfig, *, scenario: str, graph: str = "default",
              mode: str = "lockstep", rate: float = 0.0, record: str | None = None,
              keep_running: bool = False, storage: str = "mcap",
              ready_timeout: float = READY_TIMEOUT, nodes: Sequence[str] | None = None,
              run_id: str | None = None, realtime_priority: int = 0, cpus: str | None = None,
              say: Callable[[str], None] | None = None) -> LaunchResult:
    """Launch the graph for one run of ``cfg`` and return how it ended.

    ``scenario`` is the scenario as the user named it (a built-in name or a file);
    ``say`` receives progress lines (default: print to stdout). ``nodes``: only these
    nodes of the graph start here, the others on other hosts (the host with the plant
    coordinates, see the module's docstring); ``run_id`` pins the run's id (a joining
    host then refuses any other run). ``realtime_priority`` (SCHED_FIFO, 0: normal) and
    ``cpus`` (``auto``, ``none``, ``NAME=CPU,...``) apply to the sample node processes.
    """
    out = say or (lambda s: print(f"twomass launch: {s}", flush=True))
    dom = os.environ.get("ROS_DOMAIN_ID", "0")
    if not (dom.isdigit() and 0 <= int(dom) <= 232):
        raise ConfigError(f"ROS_DOMAIN_ID={dom!r}: expected an integer from 0 to 232")
    if run_id is not None and not _RUN_ID.match(run_id):
        raise ConfigError(f"--run-id {run_id!r}: expected a letter, then letters, digits "
                          "and _ (at most 64), e.g. the id the coordinating host printed")
    spec = graphs.load_graph(graph)
    if record is not None and Path(record).exists():
        raise ConfigError(f"output bag '{record}' already exists (expected a new folder: "
                          "choose another --record or delete that bag)")
    from twomass_estimators import registry

    known = registry.available()
    for name in cfg.estimators:
        if name not in known:
            raise ConfigError(f"unknown estimator {name!r} (expected one of: "
                              f"{', '.join(known) or 'none'})")
    run_dir = Path(tempfile.mkdtemp(prefix="twomass-launch-"))
    try:
        scen = _scenario_for_nodes(cfg, scenario, run_dir)
        planned = graphs.plan(spec, cfg, scenario=scen, mode=mode, rate=rate,
                              keep_running=keep_running, record=record, storage=storage)
        _one_per_role(planned, spec.name)
        local = _select(planned, spec, nodes, record)
        env = _sched_env(local, realtime_priority, cpus, out)
    except BaseException:
        shutil.rmtree(run_dir, ignore_errors=True)
        raise
    rid = run_id or "run_" + uuid.uuid4().hex[:12]  # never read as a number by the params file
    n = cfg.scenario.n_samples(cfg.plant.Ts)
    res = LaunchResult(1, n, 0.0, logs=run_dir, samples_time=n * cfg.plant.Ts)
    g = _Graph(planned, run_dir, out, local, env)
    ctx = _Run(cfg, spec, mode, dom, rid, res, g, out, ready_timeout, keep_running)
    if any(p.role == "plant" for p in local):
        return ctx.coordinate()
    return ctx.join(run_id)


@dataclass
class _Run:
    """One launch: the coordinating host's or a joining host's part of a run."""

    cfg: RunConfig
    spec: graphs.GraphSpec
    mode: str
    dom: str
    run_id: str
    res: LaunchResult
    g: _Graph
    out: Callable[[str], None]
    ready_timeout: float
    keep_running: bool

    def _set_run_id(self) -> None:
        for node_spec in self.g.local:
            if node_spec.role == "recorder":
                # The recorder refuses the run record of any other run (two graphs, one domain).
                node_spec.parameters["run_id"] = self.run_id

    def _info_topic(self) -> Any:
        from std_msgs.msg import String

        from twomass_nodes.qos import LATCHED_QOS

        return self.g.node.create_publisher(String, topics.RUN_INFO, LATCHED_QOS)

    def _connect(self, hosts: _Hosts | None, coordinator: str = "") -> bool:
        """Wait until the whole graph is connected (and, coordinating, every joining host
        ready); False with ``res.message`` set if it is not."""
        g, res = self.g, self.res
        end = time.monotonic() + self.ready_timeout
        while True:
            up = set(g.names())
            missing = g.missing()
            if hosts is not None and not coordinator:
                missing += hosts.not_ready(up, self.run_id)
            if not missing:
                break
            if (d := g.dead()) is not None:
                _died(res, g, d, "while starting")
                return False
            if dup := g.duplicates():
                res.message = _busy_domain(self.dom, dup)
                return False
            if coordinator and hosts is not None and hosts.said.get(coordinator, {}).get("end"):
                res.message = (f"the coordinating host ended the run before it began: "
                               f"{hosts.said[coordinator].get('message') or 'no reason given'}")
                return False
            if coordinator and "/" + coordinator not in up:
                res.message = f"the coordinating launcher {coordinator} left before the run"
                return False
            if time.monotonic() > end:
                res.message = (f"graph not connected within {self.ready_timeout:g} s; "
                               f"waiting for: {'; '.join(missing)}")
                return False
            g.spin(0.1)
        if dup := g.duplicates():
            res.message = _busy_domain(self.dom, dup)
            return False
        return True

    def coordinate(self) -> LaunchResult:
        """The host with the plant: check the domain, start, connect, run, stop."""
        from rclpy.executors import ExternalShutdownException
        from std_msgs.msg import String

        from twomass_nodes.paramclient import set_parameter

        g, res, out, cfg, mode = self.g, self.res, self.out, self.cfg, self.mode
        n = res.samples
        plant_fqn = next(p.fqn for p in g.local if p.role == "plant")
        remote = [p for p in g.nodes if p not in g.local]
        split = bool(remote)
        self._set_run_id()
        t_start = 0.0
        hosts: _Hosts | None = None
        try:
            g.open_node(mode == "realtime")
            # Created first: a recorder subscribes to a topic once it sees its publisher.
            pub = self._info_topic()
            hosts = _Hosts(g)
            g.spin(_others_wait())
            if others := g.others():
                raise ConfigError(_busy_domain(self.dom, others))
            hosts.say(kind="coordinator", run_id=self.run_id, graph=self.spec.name, mode=mode,
                      record=json.loads(json.dumps(cfg.record())),
                      nodes=[p.fqn for p in g.local])
            if split:
                out(f"run {self.run_id}: starting {', '.join(p.name for p in g.local)} here; "
                    f"waiting for {', '.join(p.name for p in remote)} from other hosts")
            g.start()
            res.pids = {fqn: p.popen.pid for p in g.procs for fqn in p.fqns}
            # 1. every node up and connected, every joining host ready
            if not self._connect(hosts):
                return res
            # 2. the run record, latched, seen by the recorder before the first sample
            info = {**cfg.record(), "source": "launch", "samples": n, "mode": mode,
                    "graph": self.spec.name, "run_id": self.run_id}
            pub.publish(String(data=json.dumps(info, sort_keys=True)))
            g.spin(SETTLE)
            # 3. go
            out(f"graph {self.spec.name} connected ({len(g.nodes)} nodes"
                f"{f', {len(remote)} on other hosts' if split else ''}); running "
                f"{cfg.scenario.name} ({n} samples, {mode}"
                f"{f', rate {self._rate():g}' if self._rate() else ''})")
            set_parameter(g.node, g.executor, plant_fqn, "running", "true")
            t_start = time.perf_counter()
            next_check = time.monotonic() + REMOTE_CHECK
            # 4. watch
            while True:
                self._watch_lost(t_start)
                d = g.dead()
                if d is not None:
                    if plant_fqn in d.fqns and d.popen.returncode == 0:
                        # The plant's own figure leaves out process exit and polling here.
                        m = re.search(r"simulated in ([\d.]+) s", d.tail(20))
                        res.wall = float(m.group(1)) if m else time.perf_counter() - t_start
                        break
                    return _died(res, g, d, f"at {time.perf_counter() - t_start:.2f} s")
                if time.monotonic() >= next_check and (split or hosts.joiners(self.run_id)):
                    next_check = time.monotonic() + REMOTE_CHECK
                    if self._remote_fault(hosts, remote, time.perf_counter() - t_start):
                        return res
                g.spin(0.05)
            # Late messages (the last command, final diagnostics) still reach the recorder.
            g.spin(1.2 if mode == "realtime" else 0.3)
            res.code = 0
            res.message = (f"run complete: {n} samples in {res.wall:.2f} s "
                           f"({res.rtf:.2f}x real time)")
            return res
        except (KeyboardInterrupt, ExternalShutdownException):
            res.wall = time.perf_counter() - t_start if t_start else 0.0
            res.code = 0 if self.keep_running else 1
            res.message = "stopped by the user"
            return res
        except ConfigError:
            if not g.procs:  # refused before anything started: nothing to look at
                shutil.rmtree(g.run_dir, ignore_errors=True)
            raise
        finally:
            res.diagnostics = dict(g.diagnostics)
            joined = bool(hosts and hosts.joiners(self.run_id))
            if joined and hosts is not None:
                # Before this host's nodes stop: the joining hosts then stop theirs.
                hosts.say(end=True, code=res.code, message=res.message, wall=res.wall)
            self._finish()
            if joined and hosts is not None:
                hosts.wait_acked(END_ACK)
            g.close_node()
            self._drop_logs()

    def _rate(self) -> float:
        plant = next((p for p in self.g.local if p.role == "plant"), None)
        return float(plant.parameters.get("rate", 0.0)) if plant else 0.0

    def _watch_lost(self, t_start: float) -> None:
        """Start again, or let go, the processes the run does not need that died."""
        g = self.g
        for p in g.lost():
            what = f"{p.label} died ({_exit_text(p.popen.returncode or 0)}) at " \
                   f"{time.perf_counter() - t_start:.2f} s"
            if p.spec.respawn and p.respawns < graphs.MAX_RESPAWNS:
                new = g.respawn(p)
                self.out(f"{what}; started it again (pid {new.popen.pid})")
            else:
                g.procs.remove(p)
                g.gone.append(p)
                self.out(f"{what}; the run goes on without it")

    def _remote_fault(self, hosts: _Hosts | None, remote: list[NodeLaunch],
                      at: float) -> bool:
        """A joining host that failed, or a required node of another host that left."""
        res = self.res
        for name, d in (hosts.joiners(self.run_id).items() if hosts else ()):
            if d.get("end"):
                ok = d.get("code") == 0 and self.keep_running
                res.code = 0 if ok else 1
                res.message = (f"host {name} ended its part at {at:.2f} s: "
                               f"{d.get('message') or 'no reason given'}")
                return True
        up = set(self.g.names())
        gone = [p.fqn for p in remote if p.required and p.fqn not in up]
        if gone:
            res.code = 1
            res.failed = ", ".join(gone)
            res.message = (f"node {', '.join(gone)} (on another host) left the graph at "
                           f"{at:.2f} s; stopped the nodes here")
            return True
        return False

    def _finish(self) -> None:
        """Stop this host's nodes (the recorder last) and check the recorder's exit."""
        g, res = self.g, self.res
        late = g.stop()
        if late:
            res.message += f" (killed after {STOP_TIMEOUT:g} s: {', '.join(late)})"
        rec = [p for p in g.procs if p.spec.role == "recorder"]
        if rec and rec[0].popen.returncode not in (0, None) and res.code == 0:
            res.code = 1
            res.failed = rec[0].spec.fqn
            res.message = (f"recorder {rec[0].spec.fqn} ended with "
                           f"{_exit_text(rec[0].popen.returncode)}: {rec[0].tail()}")

    def _drop_logs(self) -> None:
        if self.res.code == 0:
            # Logs are kept only when something went wrong.
            shutil.rmtree(self.g.run_dir, ignore_errors=True)
            self.res.logs = None

    def join(self, pinned: str | None) -> LaunchResult:
        """A host without the plant: find the coordinator, start, connect, follow, stop."""
        from rclpy.executors import ExternalShutdownException
        from std_msgs.msg import String

        from twomass_nodes.qos import LATCHED_QOS

        g, res, out, cfg, mode = self.g, self.res, self.out, self.cfg, self.mode
        hosts: _Hosts | None = None
        started = False
        t_start = 0.0
        seen: list[str] = []  # run ids of the run records received
        try:
            g.open_node(mode == "realtime", JOIN_PREFIX)
            hosts = _Hosts(g)

            def on_info(msg: Any) -> None:
                with contextlib.suppress(ValueError, AttributeError):
                    seen.append(str(json.loads(msg.data).get("run_id", "")))

            g.node.create_subscription(String, topics.RUN_INFO, on_info, LATCHED_QOS)
            # 1. the coordinating host (the one that starts the plant)
            out(f"joining: waiting for the host that starts the plant (ROS_DOMAIN_ID="
                f"{self.dom}, at most {self.ready_timeout:g} s)")
            end = time.monotonic() + self.ready_timeout
            while True:
                coords = hosts.coordinators(set(g.names()))
                if len(coords) > 1:
                    raise ConfigError(_busy_domain(self.dom, [
                        f"coordinating launchers {', '.join(c['launcher'] for c in coords)}"]))
                if coords:
                    break
                if time.monotonic() > end:
                    raise ConfigError(
                        f"no host started the plant of a run on ROS_DOMAIN_ID={self.dom} "
                        f"within {self.ready_timeout:g} s (expected twomass launch --nodes "
                        "with the plant on another host, the same ROS_DOMAIN_ID and a "
                        "discovery range that reaches it, e.g. "
                        "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET)")
                g.spin(0.1)
            coord = coords[0]
            boss = str(coord["launcher"])
            if pinned and coord.get("run_id") != pinned:
                raise ConfigError(f"the run on ROS_DOMAIN_ID={self.dom} is "
                                  f"{coord.get('run_id')} (launcher {boss}), expected "
                                  f"--run-id {pinned}: another graph runs on this domain")
            here = {"graph": self.spec.name, "mode": mode,
                    "record": json.loads(json.dumps(cfg.record()))}
            diff = _difference({k: coord.get(k) for k in here}, here)
            if diff:
                raise ConfigError(f"this host's run differs from the one coordinated by "
                                  f"{boss} ({diff}); expected the same graph, mode and "
                                  "run options on every host")
            if others := g.others(joining=True):
                raise ConfigError(_busy_domain(self.dom, others))
            self.run_id = str(coord["run_id"])
            self._set_run_id()
            theirs = set(coord.get("nodes", []))
            for p in g.local:
                if p.role == "recorder" and p.fqn in theirs:
                    p.name = f"{p.name}_{_host_tag()}"  # each recording host has its own
            hosts.say(kind="joiner", run_id=self.run_id, ready=False,
                      nodes=[p.fqn for p in g.local])
            out(f"joining run {self.run_id} of {boss}: starting "
                f"{', '.join(p.name for p in g.local)}")
            g.start()
            started = True
            res.pids = {fqn: p.popen.pid for p in g.procs for fqn in p.fqns}
            # 2. the whole graph connected: say so, then wait for the run to begin
            if not self._connect(hosts, boss):
                return res
            hosts.say(ready=True)
            out(f"graph {self.spec.name} connected ({len(g.nodes)} nodes, {len(g.local)} "
                "here); the coordinating host starts the run")
            next_check = time.monotonic() + REMOTE_CHECK
            while True:
                if t_start == 0.0 and self.run_id in seen:
                    t_start = time.perf_counter()
                    out(f"running {cfg.scenario.name} ({res.samples} samples, {mode})")
                self._watch_lost(t_start or time.perf_counter())
                d = g.dead()
                if d is not None:
                    at = f"at {time.perf_counter() - t_start:.2f} s" if t_start else \
                        "before the run"
                    return _died(res, g, d, at)
                c = hosts.said.get(boss, {})
                if c.get("end"):
                    g.spin(1.2 if mode == "realtime" else 0.3)  # late samples to the recorder
                    res.wall = float(c.get("wall") or 0.0)
                    res.code = 0 if c.get("code") == 0 else 1
                    res.message = (f"run {self.run_id} ended on the coordinating host: "
                                   f"{c.get('message') or 'no reason given'}")
                    return res
                if time.monotonic() >= next_check:
                    next_check = time.monotonic() + REMOTE_CHECK
                    if "/" + boss not in set(g.names()):
                        res.message = (f"the coordinating launcher {boss} left without "
                                       "saying how the run ended; stopped the nodes here")
                        return res
                g.spin(0.05)
        except (KeyboardInterrupt, ExternalShutdownException):
            res.wall = time.perf_counter() - t_start if t_start else 0.0
            res.code = 0 if self.keep_running else 1
            res.message = "stopped by the user"
            return res
        except ConfigError:
            if not g.procs:  # refused before anything started: nothing to look at
                shutil.rmtree(g.run_dir, ignore_errors=True)
            raise
        finally:
            res.diagnostics = dict(g.diagnostics)
            if started and hosts is not None:
                hosts.say(end=True, code=res.code, message=res.message)
            self._finish()
            if started and hosts is not None:
                hosts.wait_acked(1.0)
            g.close_node()
            self._drop_logs()


def _others_wait() -> float:
    """How long to look for another graph: longer when discovery goes beyond loopback."""
    rng = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST").upper()
    return OTHERS_WAIT if rng in ("LOCALHOST", "OFF") else OTHERS_WAIT_NETWORK


def _host_tag() -> str:
    """This host's name as a node-name suffix (letters, digits and _)."""
    tag = re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname()) or "host"
    return tag if tag[0].isalpha() else "h" + tag


def _started_before(fqn: str, started_us: int) -> bool:
    """Whether ``fqn`` is a launcher's node that started before ``started_us``."""
    name = fqn.rsplit("/", 1)[-1]
    if not name.startswith(LAUNCHER_PREFIX):
        return False
    stamp, _, pid = name[len(LAUNCHER_PREFIX):].partition("_")
    if pid == str(os.getpid()):
        # An earlier run of this same process (run_graph returns only once a run is
        # over), whose departure discovery has not passed on yet.
        return False
    return not stamp.isdigit() or int(stamp) < started_us


def _busy_domain(dom: str, found: list[str]) -> str:
    """The refusal when another graph runs on this domain, with how to pick another."""
    other = (int(dom) + 1) % 233 if dom.isdigit() else 1
    return (f"another twomass graph is running on ROS_DOMAIN_ID={dom} (found "
            f"{', '.join(found[:4])}); stop it, or give this run a domain of its own, "
            f"e.g. ROS_DOMAIN_ID={other} twomass launch ...")


def _one_per_role(nodes: list[NodeLaunch], graph: str) -> None:
    """A graph with two nodes in one role (two plants, two controllers...) is refused."""
    seen: dict[str, str] = {}
    for spec in nodes:
        if spec.role in ("plant", "controller", "reference", "recorder"):
            if spec.role in seen:
                raise ConfigError(f"graph {graph!r}: two {spec.role} nodes ({seen[spec.role]} "
                                  f"and {spec.fqn}); expected one node per role")
            seen[spec.role] = spec.fqn


def _died(res: LaunchResult, g: _Graph, d: _Proc, when: str) -> LaunchResult:
    """Fill ``res`` for a node that exited before the run was complete."""
    res.code = 1
    res.failed = ", ".join(d.fqns)
    tail = d.tail()
    res.message = (f"{d.label} died ({_exit_text(d.popen.returncode or 0)}) {when}; "
                   f"stopped the others{': ' + tail if tail else ''}")
    return res
