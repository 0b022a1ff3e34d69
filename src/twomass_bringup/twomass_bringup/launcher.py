"""The launcher: every node of a graph as its own process, one run from start to end.

A graph file may put several nodes into one shared process (``process: NAME``, run by
``twomass-nodes``); such a process counts as all of its nodes: it is named with them,
and it holds the plant, its exit 0 ends the run.

Sequence: start the processes; wait until every node is up and has published and
subscribed what its role needs (so no first sample is lost); publish the run record
latched on /twomass/run_info; set the plant's ``running`` parameter; watch the
processes until the plant ends the run; stop the rest (the recorder last, so it keeps
everything). A node that dies stops the run, and the result names it.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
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
# announces a participant within a few tens of ms, so this is ample.
OTHERS_WAIT = 0.5
LAUNCHER_PREFIX = "twomass_launch_"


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

    def __init__(self, nodes: list[NodeLaunch], run_dir: Path, say: Callable[[str], None]):
        self.nodes = nodes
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
        for spec in self.nodes:
            pfile = pfiles[spec.fqn] = self.run_dir / f"{spec.name}.params.yaml"
            pfile.write_text(yaml.safe_dump({"/**": {"ros__parameters": spec.parameters}},
                                            sort_keys=False))
        started: set[str] = set()
        for spec in self.nodes:
            if not spec.process:
                argv = spec.argv(pfiles[spec.fqn], bin_dir)
                p = self._popen(argv, self.run_dir / f"{spec.name}.log", spec, [],
                                f"node {spec.fqn}")
                self.say(f"started {spec.fqn} ({Path(argv[0]).name}, pid {p.popen.pid})")
            elif spec.process not in started:
                started.add(spec.process)
                members = [m for m in self.nodes if m.process == spec.process]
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
        try:
            popen = subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=_die_with_parent)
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

    def open_node(self, realtime: bool) -> None:
        """The launcher's own node: graph queries, run_info, parameter client."""
        import rclpy

        from twomass_nodes.executor import make_executor

        if not rclpy.ok():
            rclpy.init(args=[])
        self.node = rclpy.create_node(f"{LAUNCHER_PREFIX}{self.started}_{os.getpid()}")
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
            self.diagnostics[st.name] = {kv.key: kv.value for kv in st.values}

    def spin(self, seconds: float) -> None:
        """Serve the launcher's node for ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(left, 0.1))

    def others(self) -> list[str]:
        """What shows that another graph runs on this domain: its launcher, nodes, topics."""
        names = [(ns.rstrip("/") + "/" + n) if ns not in ("", "/") else "/" + n
                 for n, ns in self.node.get_node_names_and_namespaces()]
        ours = {spec.fqn for spec in self.nodes}
        # Of two launchers that start together, the later one gives way.
        found = sorted({n for n in names if n in ours or _started_before(n, self.started)})
        for topic in (topics.MEASUREMENT, topics.COMMAND):
            if self.node.count_publishers(topic):
                found.append(f"a publisher of {topic}")
        return found

    def duplicates(self) -> list[str]:
        """Node names of this graph that are up more than once (a second graph's nodes)."""
        names = [(ns.rstrip("/") + "/" + n) if ns not in ("", "/") else "/" + n
                 for n, ns in self.node.get_node_names_and_namespaces()]
        return sorted({n for n in names if names.count(n) > 1
                       and n in {spec.fqn for spec in self.nodes}})

    def missing(self) -> list[str]:
        """What is not up yet: nodes, or a node's publications and subscriptions."""
        have = {(ns.rstrip("/") + "/" + n) if ns not in ("", "/") else "/" + n
                for n, ns in self.node.get_node_names_and_namespaces()}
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


def run_graph(cfg: RunConfig, *, scenario: str, graph: str = "default",
              mode: str = "lockstep", rate: float = 0.0, record: str | None = None,
              keep_running: bool = False, storage: str = "mcap",
              ready_timeout: float = READY_TIMEOUT,
              say: Callable[[str], None] | None = None) -> LaunchResult:
    """Launch the graph for one run of ``cfg`` and return how it ended.

    ``scenario`` is the scenario as the user named it (a built-in name or a file);
    ``say`` receives progress lines (default: print to stdout).
    """
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import String

    from twomass_nodes.paramclient import set_parameter
    from twomass_nodes.qos import LATCHED_QOS

    out = say or (lambda s: print(f"twomass launch: {s}", flush=True))
    dom = os.environ.get("ROS_DOMAIN_ID", "0")
    if not (dom.isdigit() and 0 <= int(dom) <= 232):
        raise ConfigError(f"ROS_DOMAIN_ID={dom!r}: expected an integer from 0 to 232")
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
    scen = _scenario_for_nodes(cfg, scenario, run_dir)
    nodes = graphs.plan(spec, cfg, scenario=scen, mode=mode, rate=rate,
                        keep_running=keep_running, record=record, storage=storage)
    _one_per_role(nodes, spec.name)
    run_id = "run_" + uuid.uuid4().hex[:12]  # never read as a number by the params file
    for node_spec in nodes:
        if node_spec.role == "recorder":
            # The recorder refuses the run record of any other run (two graphs, one domain).
            node_spec.parameters["run_id"] = run_id
    n = cfg.scenario.n_samples(cfg.plant.Ts)
    res = LaunchResult(1, n, 0.0, logs=run_dir, samples_time=n * cfg.plant.Ts)
    g = _Graph(nodes, run_dir, out)
    plant_fqn = next(p.fqn for p in nodes if p.role == "plant")
    t_start = 0.0
    try:
        g.open_node(mode == "realtime")
        # Created first: a recorder subscribes to a topic once it sees its publisher.
        pub = g.node.create_publisher(String, topics.RUN_INFO, LATCHED_QOS)
        g.spin(OTHERS_WAIT)
        if others := g.others():
            shutil.rmtree(run_dir, ignore_errors=True)
            raise ConfigError(_busy_domain(dom, others))
        g.start()
        res.pids = {fqn: p.popen.pid for p in g.procs for fqn in p.fqns}
        # 1. every node up and connected
        end = time.monotonic() + ready_timeout
        while missing := g.missing():
            if (d := g.dead()) is not None:
                return _died(res, g, d, "while starting")
            if dup := g.duplicates():
                res.message = _busy_domain(dom, dup)
                return res
            if time.monotonic() > end:
                res.message = (f"graph not connected within {ready_timeout:g} s; waiting "
                               f"for: {'; '.join(missing)}")
                return res
            g.spin(0.1)
        if dup := g.duplicates():
            res.message = _busy_domain(dom, dup)
            return res
        # 2. the run record, latched, seen by the recorder before the first sample
        info = {**cfg.record(), "source": "launch", "samples": n, "mode": mode,
                "graph": spec.name, "run_id": run_id}
        pub.publish(String(data=json.dumps(info, sort_keys=True)))
        g.spin(SETTLE)
        # 3. go
        out(f"graph {spec.name} connected ({len(nodes)} nodes); running {cfg.scenario.name} "
            f"({n} samples, {mode}{f', rate {rate:g}' if rate else ''})")
        set_parameter(g.node, g.executor, plant_fqn, "running", "true")
        t_start = time.perf_counter()
        # 4. watch
        while True:
            for p in g.lost():
                what = f"{p.label} died ({_exit_text(p.popen.returncode or 0)}) at " \
                       f"{time.perf_counter() - t_start:.2f} s"
                if p.spec.respawn and p.respawns < graphs.MAX_RESPAWNS:
                    new = g.respawn(p)
                    out(f"{what}; started it again (pid {new.popen.pid})")
                else:
                    g.procs.remove(p)
                    g.gone.append(p)
                    out(f"{what}; the run goes on without it")
            d = g.dead()
            if d is not None:
                if plant_fqn in d.fqns and d.popen.returncode == 0:
                    # The plant's own figure leaves out process exit and polling here.
                    m = re.search(r"simulated in ([\d.]+) s", d.tail(20))
                    res.wall = float(m.group(1)) if m else time.perf_counter() - t_start
                    break
                return _died(res, g, d, f"at {time.perf_counter() - t_start:.2f} s")
            g.spin(0.05)
        # Late messages (the last command, final diagnostics) still reach the recorder.
        g.spin(1.2 if mode == "realtime" else 0.3)
        res.code = 0
        res.message = (f"run complete: {n} samples in {res.wall:.2f} s "
                       f"({res.rtf:.2f}x real time)")
        return res
    except (KeyboardInterrupt, ExternalShutdownException):
        res.wall = time.perf_counter() - t_start if t_start else 0.0
        res.code = 0 if keep_running else 1
        res.message = "stopped by the user"
        return res
    finally:
        res.diagnostics = dict(g.diagnostics)
        late = g.stop()
        if late:
            res.message += f" (killed after {STOP_TIMEOUT:g} s: {', '.join(late)})"
        rec = [p for p in g.procs if p.spec.role == "recorder"]
        if rec and rec[0].popen.returncode not in (0, None) and res.code == 0:
            res.code = 1
            res.failed = rec[0].spec.fqn
            res.message = (f"recorder {rec[0].spec.fqn} ended with "
                           f"{_exit_text(rec[0].popen.returncode)}: {rec[0].tail()}")
        g.close_node()
        if res.code == 0:
            # Logs are kept only when something went wrong.
            shutil.rmtree(run_dir, ignore_errors=True)
            res.logs = None


def _started_before(fqn: str, started_us: int) -> bool:
    """Whether ``fqn`` is a launcher's node that started before ``started_us``."""
    name = fqn.rsplit("/", 1)[-1]
    if not name.startswith(LAUNCHER_PREFIX):
        return False
    stamp = name[len(LAUNCHER_PREFIX):].split("_", 1)[0]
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
