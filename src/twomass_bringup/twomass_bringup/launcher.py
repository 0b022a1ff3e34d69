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
import json
import os
import re
import shutil
import socket
import tempfile
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from twomass_bringup import graph as graphs
from twomass_bringup.discovery import Discovery
from twomass_bringup.graph import NodeLaunch
from twomass_bringup.hosts import (
    COORDINATOR,
    JOIN_PREFIX,
    JOINER,
    HostMessage,
    Hosts,
    difference,
    select_nodes,
)
from twomass_bringup.processes import STOP_TIMEOUT, Proc, Processes, exit_text
from twomass_bringup.scheduling import sched_env
from twomass_common import topics
from twomass_common.errors import ConfigError
from twomass_common.scenarios import BUILTIN
from twomass_nodes.locks import busy_domain, domain_lock
from twomass_sim.runconfig import RunConfig

__all__ = ["LaunchResult", "run_graph"]

READY_TIMEOUT = 60.0  # s for every process to start and connect (imports, DDS discovery)
SETTLE = 0.3  # s between "every endpoint visible" and the first sample: DDS matching
START_WAIT = 30.0  # s for the plant to answer the start (its parameter services, on a busy machine)
# s to look for another graph on the domain before starting: loopback discovery
# announces a participant within a few tens of ms, so this is ample; over a network
# (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET or SYSTEM_DEFAULT) a busy host may take longer.
OTHERS_WAIT = 0.5
OTHERS_WAIT_NETWORK = 2.0
# s more, at most, for a launcher seen on the domain to say when it started (its latched
# message follows its node's discovery closely); one still silent counts as earlier.
HEAR_WAIT = 3.0
REMOTE_CHECK = 1.0  # s between two looks whether the other hosts' nodes are still up
END_ACK = 3.0  # s the coordinator waits for the joiners to acknowledge the end of the run
JOIN_END_ACK = 1.0  # s a joining host waits for the coordinator to acknowledge its end
# s, at most, between the plant's exit and its end-of-run record reaching the launcher
# (the plant waits for its subscribers' acknowledgements before it exits).
RUN_END_WAIT = 0.5
# Above this share of missed plant periods a real-time run is reported as not keeping up.
KEEP_UP_SHARE = 0.01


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
    watchdog_trips: int = 0  # the plant's command watchdog over the run (real time)

    def keep_up_warning(self, plant: str = "/plant") -> str:
        """In words, where a real-time run's loop did not keep its period: the plant
        missed more than KEEP_UP_SHARE of its periods, or its command watchdog tripped
        (the controller's commands came too late). "" when it kept up. Only a real-time
        run's figures mean this; a lockstep plant misses no period by construction."""
        d = self.diagnostics.get(plant)
        missed = int(d.get("missed", 0)) if d else 0
        periods = missed + (int(d.get("ticks", 0)) if d else 0)
        share = missed / periods if periods else 0.0
        if share <= KEEP_UP_SHARE and self.watchdog_trips == 0:
            return ""
        return (f"the loop did not keep its period: {plant} missed {missed} of {periods} "
                f"periods ({share * 100:.1f} %) and its command watchdog tripped "
                f"{self.watchdog_trips} times, so the figures of this run are not the "
                "rig's: run fewer nodes, --graph fast, or --realtime-priority 80 --cpus "
                "auto (docs/graph.md, real-time mode)")


def _scenario_for_nodes(cfg: RunConfig, scenario: str, run_dir: Path) -> str:
    """A built-in name as is; anything else as the resolved scenario written to a file."""
    if scenario in BUILTIN:
        return scenario
    path = run_dir / "scenario.yaml"
    path.write_text(yaml.safe_dump(cfg.scenario.to_dict(), sort_keys=False))
    return str(path)


_RUN_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")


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
    dom = os.environ.get("ROS_DOMAIN_ID", "0")
    if not (dom.isdigit() and 0 <= int(dom) <= 232):
        raise ConfigError(f"ROS_DOMAIN_ID={dom!r}: expected an integer from 0 to 232")
    with domain_lock(dom, whole_graph=nodes is None):
        return _run_graph(cfg, dom, scenario=scenario, graph=graph, mode=mode, rate=rate,
                          record=record, keep_running=keep_running, storage=storage,
                          ready_timeout=ready_timeout, nodes=nodes, run_id=run_id,
                          realtime_priority=realtime_priority, cpus=cpus, say=say)


def _run_graph(cfg: RunConfig, dom: str, *, scenario: str, graph: str, mode: str,
               rate: float, record: str | None, keep_running: bool, storage: str,
               ready_timeout: float, nodes: Sequence[str] | None, run_id: str | None,
               realtime_priority: int, cpus: str | None,
               say: Callable[[str], None] | None) -> LaunchResult:
    """``run_graph`` once the domain is checked and this machine's lock of it is held."""
    out = say or (lambda s: print(f"twomass launch: {s}", flush=True))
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
        local = select_nodes(planned, spec, nodes, record)
        env = sched_env(local, realtime_priority, cpus, out)
    except BaseException:
        shutil.rmtree(run_dir, ignore_errors=True)
        raise
    rid = run_id or "run_" + uuid.uuid4().hex[:12]  # never read as a number by the params file
    n = cfg.scenario.n_samples(cfg.plant.Ts)
    res = LaunchResult(1, n, 0.0, logs=run_dir, samples_time=n * cfg.plant.Ts)
    procs = Processes(local, run_dir, out, env)
    procs.prepare()
    run = _Run(cfg, spec, mode, dom, rid, res, procs, Discovery(planned, local), out,
               ready_timeout, keep_running)
    if any(p.role == "plant" for p in local):
        return run.guarded(run.coordinate, END_ACK)
    return run.guarded(lambda: run.join(run_id), JOIN_END_ACK)


@dataclass
class _Run:
    """One launch: the coordinating host's or a joining host's part of a run."""

    cfg: RunConfig
    spec: graphs.GraphSpec
    mode: str
    dom: str
    run_id: str
    res: LaunchResult
    procs: Processes
    ros: Discovery
    out: Callable[[str], None]
    ready_timeout: float
    keep_running: bool
    hosts: Hosts | None = None
    t_start: float = 0.0  # perf_counter at the start of the run (0: not started)
    started: bool = False  # joining: this host's nodes were started

    def guarded(self, part: Callable[[], LaunchResult], ack: float) -> LaunchResult:
        """Run ``part`` (coordinate or join); whatever ends it, stop this host's nodes.

        Ctrl-C is a result ("stopped by the user"), a refusal propagates. Other hosts
        that wait for this host's word hear how its part ended before its nodes stop
        (they then stop theirs), and have ``ack`` s to acknowledge it.
        """
        from rclpy.executors import ExternalShutdownException

        res = self.res
        try:
            return part()
        except (KeyboardInterrupt, ExternalShutdownException):
            res.wall = time.perf_counter() - self.t_start if self.t_start else 0.0
            res.code = 0 if self.keep_running else 1
            res.message = "stopped by the user"
            return res
        except ConfigError:
            if not self.procs.procs:  # refused before anything started: nothing to look at
                shutil.rmtree(self.procs.run_dir, ignore_errors=True)
            raise
        finally:
            res.diagnostics = dict(self.ros.diagnostics)
            hosts = self.hosts if self._heard_by_others() else None
            if hosts is not None:
                hosts.say(end=True, code=res.code, message=res.message, wall=res.wall)
            self._finish()
            if hosts is not None:
                hosts.wait_acked(ack)
            self.ros.close()
            self._drop_logs()

    def _heard_by_others(self) -> bool:
        """Whether other hosts wait for this host's word on how its part ended."""
        if self.hosts is None:
            return False
        if any(p.role == "plant" for p in self.procs.local):
            return bool(self.hosts.joiners(self.run_id))
        return self.started

    def _set_run_id(self) -> None:
        for node_spec in self.procs.local:
            if node_spec.role == "recorder":
                # The recorder refuses the run record of any other run (two graphs, one domain).
                node_spec.parameters["run_id"] = self.run_id

    def _info_topic(self) -> Any:
        from std_msgs.msg import String

        from twomass_nodes.qos import LATCHED_QOS

        return self.ros.node.create_publisher(String, topics.RUN_INFO, LATCHED_QOS)

    def _connect(self, coordinator: str = "") -> bool:
        """Wait until the whole graph is connected (and, coordinating, every joining host
        ready); False with ``res.message`` set if it is not."""
        ros, res, hosts = self.ros, self.res, self.hosts
        end = time.monotonic() + self.ready_timeout
        while True:
            up = set(ros.names())
            missing = ros.missing()
            if hosts is not None and not coordinator:
                missing += hosts.not_ready(up, self.run_id)
            if not missing:
                break
            if (d := self.procs.dead()) is not None:
                _died(res, d, "while starting")
                return False
            if dup := ros.duplicates():
                res.message = busy_domain(self.dom, dup)
                return False
            said = hosts.said.get(coordinator) if hosts is not None and coordinator else None
            if said is not None and said.end:
                res.message = (f"the coordinating host ended the run before it began: "
                               f"{said.message or 'no reason given'}")
                return False
            if coordinator and "/" + coordinator not in up:
                res.message = f"the coordinating launcher {coordinator} left before the run"
                return False
            if time.monotonic() > end:
                res.message = (f"graph not connected within {self.ready_timeout:g} s; "
                               f"waiting for: {'; '.join(missing)}")
                return False
            ros.spin(0.1)
        if dup := ros.duplicates():
            res.message = busy_domain(self.dom, dup)
            return False
        return True

    def coordinate(self) -> LaunchResult:
        """The host with the plant: check the domain, start, connect, run, stop."""
        from rclpy.parameter import Parameter
        from std_msgs.msg import String

        from twomass_nodes.paramclient import set_again

        procs, ros, res, out, cfg, mode = (self.procs, self.ros, self.res, self.out,
                                           self.cfg, self.mode)
        n = res.samples
        plant_fqn = next(p.fqn for p in procs.local if p.role == "plant")
        remote = [p for p in ros.nodes if p not in procs.local]
        split = bool(remote)
        self._set_run_id()
        ros.open(mode == "realtime")
        # Created first: a recorder subscribes to a topic once it sees its publisher.
        pub = self._info_topic()
        hosts = self.hosts = Hosts(ros.node, ros.started)
        ros.spin(_others_wait())
        # Of two launchers that start together the later one gives way: hear when each
        # one seen here started.
        ros.spin_until(lambda: not hosts.unheard(ros.launchers()), HEAR_WAIT)
        if others := ros.others(lambda name: hosts.started_before(name, ros.started)):
            raise ConfigError(busy_domain(self.dom, others))
        hosts.say(kind=COORDINATOR, run_id=self.run_id, graph=self.spec.name, mode=mode,
                  record=json.loads(json.dumps(cfg.record())),
                  nodes=[p.fqn for p in procs.local])
        if split:
            out(f"run {self.run_id}: starting {', '.join(p.name for p in procs.local)} here; "
                f"waiting for {', '.join(p.name for p in remote)} from other hosts")
        procs.start()
        res.pids = procs.pids()
        # 1. every node up and connected, every joining host ready
        if not self._connect():
            return res
        # 2. the run record, latched, seen by the recorder before the first sample
        info = {**cfg.record(), "source": "launch", "samples": n, "mode": mode,
                "graph": self.spec.name, "run_id": self.run_id}
        pub.publish(String(data=json.dumps(info, sort_keys=True)))
        ros.spin(SETTLE)
        # 3. go
        out(f"graph {self.spec.name} connected ({len(ros.nodes)} nodes"
            f"{f', {len(remote)} on other hosts' if split else ''}); running "
            f"{cfg.scenario.name} ({n} samples, {mode}"
            f"{f', rate {self._rate():g}' if self._rate() else ''})")
        # Asked again until answered: a lost answer would otherwise wait out START_WAIT.
        set_again(ros.node, ros.executor, plant_fqn, Parameter("running", value=True),
                  START_WAIT)
        t_start = self.t_start = time.perf_counter()
        next_check = time.monotonic() + REMOTE_CHECK
        # 4. watch
        while True:
            self._watch_lost(t_start)
            if ros.run_end is not None:
                # The plant's end-of-run record: the run is complete. Its process still
                # flushes and exits meanwhile; the stop waits for it (and checks its code).
                res.wall = self._plant_wall(t_start)
                break
            d = procs.dead()
            if d is not None:
                if plant_fqn in d.fqns and d.popen.returncode == 0:
                    res.wall = self._plant_wall(t_start)
                    break
                return _died(res, d, f"at {time.perf_counter() - t_start:.2f} s")
            if time.monotonic() >= next_check and (split or hosts.joiners(self.run_id)):
                next_check = time.monotonic() + REMOTE_CHECK
                if self._remote_fault(remote, time.perf_counter() - t_start):
                    return res
            ros.spin(0.05)
        if mode == "realtime":
            # Late messages (the last commands, final diagnostics) still reach the
            # recorder. (In lockstep nothing comes after the plant's last sample but the
            # command it waited for; every node flushes to the recorder before it exits,
            # and the stop waits for that.)
            ros.spin(1.2)
        res.code = 0
        res.message = (f"run complete: {n} samples in {res.wall:.2f} s "
                       f"({res.rtf:.2f}x real time)")
        return res

    def _plant_wall(self, t_start: float) -> float:
        """The run's wall-clock time as the plant measured it, once it has exited 0.

        The plant's own figure leaves out its process exit and the polling here; without
        its end-of-run record, the time this launcher saw stands in.
        """
        seen = time.perf_counter() - t_start
        ros = self.ros
        ros.spin_until(lambda: ros.run_end is not None, RUN_END_WAIT)
        trips = (ros.run_end or {}).get("watchdog_trips")
        if isinstance(trips, int) and not isinstance(trips, bool):
            self.res.watchdog_trips = trips
        wall = (ros.run_end or {}).get("wall")
        if isinstance(wall, (int, float)) and not isinstance(wall, bool):
            return float(wall)
        return seen

    def _rate(self) -> float:
        plant = next((p for p in self.procs.local if p.role == "plant"), None)
        return float(plant.parameters.get("rate", 0.0)) if plant else 0.0

    def _watch_lost(self, t_start: float) -> None:
        """Start again, or let go, the processes the run does not need that died."""
        procs = self.procs
        for p in procs.lost():
            what = f"{p.label} died ({exit_text(p.popen.returncode or 0)}) at " \
                   f"{time.perf_counter() - t_start:.2f} s"
            if p.spec.respawn and p.respawns < graphs.MAX_RESPAWNS:
                new = procs.respawn(p)
                self.out(f"{what}; started it again (pid {new.popen.pid})")
            else:
                procs.let_go(p)
                self.out(f"{what}; the run goes on without it")

    def _remote_fault(self, remote: list[NodeLaunch], at: float) -> bool:
        """A joining host that failed, or a required node of another host that left."""
        res, hosts = self.res, self.hosts
        for name, m in (hosts.joiners(self.run_id).items() if hosts else ()):
            if m.end:
                ok = m.code == 0 and self.keep_running
                res.code = 0 if ok else 1
                res.message = (f"host {name} ended its part at {at:.2f} s: "
                               f"{m.message or 'no reason given'}")
                return True
        up = set(self.ros.names())
        gone = [p.fqn for p in remote if p.required and p.fqn not in up]
        if gone:
            res.code = 1
            res.failed = ", ".join(gone)
            res.message = (f"node {', '.join(gone)} (on another host) left the graph at "
                           f"{at:.2f} s; stopped the nodes here")
            return True
        return False

    def _finish(self) -> None:
        """Stop this host's nodes (the recorder last) and check the plant's and the
        recorder's exits."""
        procs, res = self.procs, self.res
        late = procs.stop()
        if late:
            res.message += f" (killed after {STOP_TIMEOUT:g} s: {', '.join(late)})"
        # A plant that ended the run, then failed on its way out (its last samples
        # unflushed), or a recorder that failed, fails the run.
        for role, when in (("plant", " after the run"), ("recorder", "")):
            p = next((p for p in procs.procs if p.spec.role == role), None)
            if p is not None and p.popen.returncode not in (0, None) and res.code == 0:
                res.code = 1
                res.failed = p.spec.fqn
                res.message = (f"{role} {p.spec.fqn} ended with "
                               f"{exit_text(p.popen.returncode)}{when}: {p.tail()}")

    def _drop_logs(self) -> None:
        if self.res.code == 0:
            # Logs are kept only when something went wrong.
            shutil.rmtree(self.procs.run_dir, ignore_errors=True)
            self.res.logs = None

    def _coordinator(self) -> HostMessage:
        """Wait for the one coordinating host of the domain (the one with the plant)."""
        ros, hosts = self.ros, self.hosts
        assert hosts is not None
        coords: list[HostMessage] = []

        def found() -> bool:
            coords[:] = hosts.coordinators(set(ros.names()))
            return bool(coords)

        if not ros.spin_until(found, self.ready_timeout):
            raise ConfigError(
                f"no host started the plant of a run on ROS_DOMAIN_ID={self.dom} "
                f"within {self.ready_timeout:g} s (expected twomass launch --nodes "
                "with the plant on another host, the same ROS_DOMAIN_ID and a "
                "discovery range that reaches it, e.g. "
                "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET)")
        if len(coords) > 1:
            raise ConfigError(busy_domain(self.dom, [
                f"coordinating launchers {', '.join(c.launcher for c in coords)}"]))
        return coords[0]

    def join(self, pinned: str | None) -> LaunchResult:
        """A host without the plant: find the coordinator, start, connect, follow, stop."""
        from std_msgs.msg import String

        from twomass_nodes.qos import LATCHED_QOS

        procs, ros, res, out, cfg, mode = (self.procs, self.ros, self.res, self.out,
                                           self.cfg, self.mode)
        seen: list[str] = []  # run ids of the run records received
        ros.open(mode == "realtime", JOIN_PREFIX)
        hosts = self.hosts = Hosts(ros.node, ros.started)

        def on_info(msg: Any) -> None:
            with contextlib.suppress(ValueError, AttributeError):
                seen.append(str(json.loads(msg.data).get("run_id", "")))

        ros.node.create_subscription(String, topics.RUN_INFO, on_info, LATCHED_QOS)
        # 1. the coordinating host (the one that starts the plant)
        out(f"joining: waiting for the host that starts the plant (ROS_DOMAIN_ID="
            f"{self.dom}, at most {self.ready_timeout:g} s)")
        coord = self._coordinator()
        boss = coord.launcher
        if pinned and coord.run_id != pinned:
            raise ConfigError(f"the run on ROS_DOMAIN_ID={self.dom} is "
                              f"{coord.run_id} (launcher {boss}), expected "
                              f"--run-id {pinned}: another graph runs on this domain")
        here = {"graph": self.spec.name, "mode": mode,
                "record": json.loads(json.dumps(cfg.record()))}
        there = {"graph": coord.graph, "mode": coord.mode, "record": coord.record}
        diff = difference(there, here)
        if diff:
            raise ConfigError(f"this host's run differs from the one coordinated by "
                              f"{boss} ({diff}); expected the same graph, mode and "
                              "run options on every host")
        if others := ros.others_joining():
            raise ConfigError(busy_domain(self.dom, others))
        self.run_id = coord.run_id
        self._set_run_id()
        theirs = set(coord.nodes)
        for p in procs.local:
            if p.role == "recorder" and p.fqn in theirs:
                p.name = f"{p.name}_{_host_tag()}"  # each recording host has its own
        hosts.say(kind=JOINER, run_id=self.run_id, ready=False,
                  nodes=[p.fqn for p in procs.local])
        out(f"joining run {self.run_id} of {boss}: starting "
            f"{', '.join(p.name for p in procs.local)}")
        procs.start()
        self.started = True
        res.pids = procs.pids()
        # 2. the whole graph connected: say so, then wait for the run to begin
        if not self._connect(boss):
            return res
        hosts.say(ready=True)
        out(f"graph {self.spec.name} connected ({len(ros.nodes)} nodes, {len(procs.local)} "
            "here); the coordinating host starts the run")
        next_check = time.monotonic() + REMOTE_CHECK
        while True:
            if self.t_start == 0.0 and self.run_id in seen:
                self.t_start = time.perf_counter()
                out(f"running {cfg.scenario.name} ({res.samples} samples, {mode})")
            t_start = self.t_start
            self._watch_lost(t_start or time.perf_counter())
            d = procs.dead()
            if d is not None:
                at = f"at {time.perf_counter() - t_start:.2f} s" if t_start else \
                    "before the run"
                return _died(res, d, at)
            c = hosts.said.get(boss)
            if c is not None and c.end:
                ros.spin(1.2 if mode == "realtime" else 0.3)  # late samples to the recorder
                res.wall = c.wall
                res.code = 0 if c.code == 0 else 1
                res.message = (f"run {self.run_id} ended on the coordinating host: "
                               f"{c.message or 'no reason given'}")
                return res
            if time.monotonic() >= next_check:
                next_check = time.monotonic() + REMOTE_CHECK
                if "/" + boss not in set(ros.names()):
                    res.message = (f"the coordinating launcher {boss} left without "
                                   "saying how the run ended; stopped the nodes here")
                    return res
            ros.spin(0.05)


def _others_wait() -> float:
    """How long to look for another graph: longer when discovery goes beyond loopback."""
    rng = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST").upper()
    return OTHERS_WAIT if rng in ("LOCALHOST", "OFF") else OTHERS_WAIT_NETWORK


def _host_tag() -> str:
    """This host's name as a node-name suffix (letters, digits and _)."""
    tag = re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname()) or "host"
    return tag if tag[0].isalpha() else "h" + tag


def _one_per_role(nodes: list[NodeLaunch], graph: str) -> None:
    """A graph with two nodes in one role (two plants, two controllers...) is refused."""
    seen: dict[str, str] = {}
    for spec in nodes:
        if spec.role in ("plant", "controller", "reference", "recorder"):
            if spec.role in seen:
                raise ConfigError(f"graph {graph!r}: two {spec.role} nodes ({seen[spec.role]} "
                                  f"and {spec.fqn}); expected one node per role")
            seen[spec.role] = spec.fqn


def _died(res: LaunchResult, d: Proc, when: str) -> LaunchResult:
    """Fill ``res`` for a node that exited before the run was complete."""
    res.code = 1
    res.failed = ", ".join(d.fqns)
    tail = d.tail()
    res.message = (f"{d.label} died ({exit_text(d.popen.returncode or 0)}) {when}; "
                   f"stopped the others{': ' + tail if tail else ''}")
    return res
