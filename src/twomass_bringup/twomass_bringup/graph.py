"""Graph descriptions: which node processes a launch starts, with which parameters.

A graph file (``ros_ws/graphs/*.yaml``, format in docs/graph.md) names each node, its
executable and role; the launcher gives each role the parameters of the run (scenario,
preset, plant and controller values, mode, ...) and then the file's own ``parameters``
on top. Roles also say which topics a node must have published and subscribed before
the first sample, which is how the launcher knows the graph is connected.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from twomass_common import topics
from twomass_common.config import load_yaml_mapping, to_dict
from twomass_common.errors import ConfigError
from twomass_common.loading import shorten
from twomass_control.controller import ControllerParams
from twomass_estimators import registry
from twomass_plant.params import PlantParams
from twomass_sim.runconfig import RunConfig

__all__ = ["ROLES", "GraphSpec", "NodeLaunch", "NodeSpec", "declared_parameters",
           "find_graph", "load_graph", "plan", "recorded_topics"]

ROLES = ("plant", "reference", "controller", "estimator", "recorder", "other")
# Samples the lockstep plant may run ahead of what the recorder has written: well inside
# the writers' history (qos.SAMPLE_DEPTH), so a recorder that falls behind loses nothing.
RECORDER_WINDOW = 400
MODES = ("lockstep", "realtime")
_NODE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_NODE_KEYS = {"executable", "role", "parameters", "remap", "namespace", "args", "process",
              "feedback_process", "required", "respawn"}
# Roles whose death ends the run unless the graph file says otherwise: without them
# there is no loop (an estimator that dies only costs its estimates: the controller
# falls back). A respawned node is started again, up to this many times.
REQUIRED_ROLES = ("plant", "reference", "controller", "recorder")
MAX_RESPAWNS = 3
# Console scripts whose nodes ``twomass-nodes`` can host in a shared process
# (twomass_nodes.host.HOSTABLE; not imported here: that pulls in rclpy).
HOSTABLE = ("twomass-plant", "twomass-reference", "twomass-controller", "twomass-estimator")
# Parameters every rclpy node declares itself.
_RCLPY_PARAMS = ("use_sim_time", "start_type_description_service")
# What each node of ours declares besides the fields of its config dataclass (the node
# classes in twomass_nodes; not imported here: that pulls in rclpy). A node refuses an
# undeclared override itself too; this list lets a launch refuse it before any start.
_NODE_PARAMS: dict[str, tuple[str, ...]] = {
    "twomass-plant": ("mode", "scenario", "preset", "rate", "keep_running", "timeout",
                      "running", "command_timeout", "recorder_window"),
    "twomass-reference": ("mode", "scenario", "Ts", "follow_scenario"),
    "twomass-controller": ("mode", "scenario", "feedback", "feedback_fallback",
                           "feedback_timeout"),
    "twomass-estimator": ("mode", "estimator", "model", "preset", "Ts", "autostart",
                          "follow_run"),
    "twomass-recorder": ("output", "topics", "storage", "compress", "flush_period",
                         "discovery_period", "run_id", "topic_prefixes"),
}


@dataclass(frozen=True)
class NodeSpec:
    """One entry of a graph file."""

    name: str  # may hold {estimator} for the estimator role
    executable: str
    role: str
    parameters: Mapping[str, Any] = field(default_factory=dict)
    remap: Mapping[str, str] = field(default_factory=dict)
    namespace: str = ""
    args: tuple[str, ...] = ()
    process: str = ""  # shared process (twomass-nodes) of this name; "": its own process
    feedback_process: str = ""  # estimator role: the process of the fed-back estimator
    required: bool = False  # its death ends the run
    respawn: bool = False  # started again when it dies (not in a shared process)


@dataclass(frozen=True)
class GraphSpec:
    """A whole graph file."""

    name: str
    path: Path
    namespace: str
    nodes: tuple[NodeSpec, ...]


@dataclass
class NodeLaunch:
    """One process to start: its command line, parameters and what it must connect."""

    name: str
    namespace: str
    role: str
    executable: str
    parameters: dict[str, Any]
    remap: dict[str, str]
    args: tuple[str, ...]
    publishes: list[str]
    subscribes: list[str]
    process: str = ""  # name of the shared process it runs in; "": its own process
    required: bool = True
    respawn: bool = False

    @property
    def fqn(self) -> str:
        """Fully qualified node name, e.g. /plant."""
        ns = self.namespace.rstrip("/")
        return f"{ns}/{self.name}" if ns else f"/{self.name}"

    def argv(self, params_file: Path, bin_dir: Path) -> list[str]:
        """Command line: executable --ros-args -r __node:=.. --params-file .. -r a:=b."""
        exe = self.executable
        if os.sep not in exe and (bin_dir / exe).exists():
            exe = str(bin_dir / exe)
        return [exe, *self.args, *self.ros_args(params_file)]

    def ros_args(self, params_file: Path) -> list[str]:
        """``--ros-args -r __node:=.. [-r __ns:=..] --params-file .. -r a:=b``."""
        out = ["--ros-args", "-r", f"__node:={self.name}"]
        if self.namespace not in ("", "/"):
            out += ["-r", f"__ns:={self.namespace}"]
        out += ["--params-file", str(params_file)]
        for a, b in self.remap.items():
            out += ["-r", f"{a}:={b}"]
        return out


def graphs_dir() -> Path:
    """Where named graph files are kept: $TWOMASS_GRAPHS, else this package's ``graphs``."""
    env = os.environ.get("TWOMASS_GRAPHS")
    if env:
        return Path(env)
    # Package data: the same in a source checkout, a pip install and a colcon install.
    return Path(str(resources.files("twomass_bringup") / "graphs"))


def find_graph(name_or_path: str) -> Path:
    """A graph file by path, or by name in the graphs folder (``default``)."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    cand = graphs_dir() / f"{name_or_path}.yaml"
    if cand.exists():
        return cand
    have = sorted(q.stem for q in graphs_dir().glob("*.yaml"))
    raise ConfigError(f"unknown graph {shorten(name_or_path)} (expected a YAML file or one of: "
                      f"{', '.join(have) or 'none'} in {graphs_dir()})")


def _role_of(executable: str) -> str:
    stem = Path(executable).name.removeprefix("twomass-")
    return stem if stem in ROLES else "other"


def _str_map(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a mapping")
    return {str(k): v for k, v in value.items()}


def load_graph(name_or_path: str) -> GraphSpec:
    """Read and check a graph file; anything wrong is one ConfigError line naming it."""
    path = find_graph(name_or_path)
    data = load_yaml_mapping(path, "graph file")
    where = str(path)
    extra = set(data) - {"name", "namespace", "nodes"}
    if extra:
        raise ConfigError(f"{where}: unknown key {shorten(sorted(extra)[0])} (expected: name, "
                          "namespace, nodes)")
    nodes_raw = data.get("nodes")
    if not isinstance(nodes_raw, Mapping) or not nodes_raw:
        raise ConfigError(f"{where}: 'nodes' must be a mapping of node name: {{executable: "
                          "..., role: ...}}")
    nodes: list[NodeSpec] = []
    for name, body in nodes_raw.items():
        w = f"{where}: node {shorten(name)}"
        body = body or {}
        if not isinstance(body, Mapping):
            raise ConfigError(f"{w}: expected a mapping with 'executable'")
        bad = set(body) - _NODE_KEYS
        if bad:
            raise ConfigError(f"{w}: unknown key {shorten(sorted(bad)[0])} (expected: "
                              f"{', '.join(sorted(_NODE_KEYS))})")
        exe = body.get("executable")
        if not isinstance(exe, str) or not exe:
            raise ConfigError(f"{w}: missing 'executable' (e.g. twomass-plant)")
        role = str(body.get("role", _role_of(exe)))
        if role not in ROLES:
            raise ConfigError(f"{w}: role {shorten(role)} (expected one of: {', '.join(ROLES)})")
        if not _NODE_NAME.match(str(name).replace("{estimator}", "x")):
            raise ConfigError(f"{w}: a node name is letters, digits and _ (and may hold "
                              "{estimator})")
        args = body.get("args") or []
        if not isinstance(args, list):
            raise ConfigError(f"{w}: 'args' must be a list of strings")
        process = str(body.get("process") or "")
        fb_process = str(body.get("feedback_process") or "")
        if fb_process and role != "estimator":
            raise ConfigError(f"{w}: 'feedback_process' is for role estimator only")
        for key, value in (("process", process), ("feedback_process", fb_process)):
            if not value:
                continue
            # Shared processes host the sample nodes only; the recorder must outlive the
            # plant (it is stopped last), so it never shares the plant's process.
            if not _NODE_NAME.match(value):
                raise ConfigError(f"{w}: {key} {shorten(value)}: a process name is letters, "
                                  "digits and _")
            if exe not in HOSTABLE:
                raise ConfigError(f"{w}: {shorten(key)} needs one of the executables "
                                  f"{', '.join(HOSTABLE)} (got {shorten(exe)})")
            if args:
                raise ConfigError(f"{w}: a node in a shared process takes no 'args'")
        flags = {}
        for key, default in (("required", role in REQUIRED_ROLES), ("respawn", False)):
            value = body.get(key, default)
            if not isinstance(value, bool):
                raise ConfigError(f"{w}: {shorten(key)} must be true or false (got "
                                  f"{shorten(value)})")
            flags[key] = value
        if flags["respawn"] and process:
            raise ConfigError(f"{w}: 'respawn' is for a node in its own process")
        nodes.append(NodeSpec(str(name), exe, role, _str_map(body.get("parameters"),
                                                             f"{w}: parameters"),
                              {str(k): str(v) for k, v in _str_map(body.get("remap"),
                                                                   f"{w}: remap").items()},
                              str(body.get("namespace", "")), tuple(str(a) for a in args),
                              process, fb_process, flags["required"], flags["respawn"]))
    roles = [n.role for n in nodes]
    for need in ("plant", "controller"):
        if need not in roles:
            raise ConfigError(f"{where}: the graph has no {need} node (role: {need})")
    return GraphSpec(str(data.get("name", path.stem)), path, str(data.get("namespace", "")),
                     tuple(nodes))


def declared_parameters(executable: str, *, estimator: str = "", preset: str = "rig",
                        model: str | None = None) -> frozenset[str] | None:
    """Names of the parameters a node executable declares; None for one not of ours.

    ``estimator``, ``preset`` and ``model``: for twomass-estimator, whose estimator may
    declare the fields of its own config (kalman, luenberger).
    """
    exe = Path(executable).name
    if exe not in _NODE_PARAMS:
        return None
    names = {*_RCLPY_PARAMS, *_NODE_PARAMS[exe]}
    if exe == "twomass-plant":
        names |= {f.name for f in dataclasses.fields(PlantParams)}
    elif exe == "twomass-controller":
        names |= {f.name for f in dataclasses.fields(ControllerParams)}
    elif exe == "twomass-estimator" and estimator:
        cfg = registry.config_of(estimator, preset=preset, model=model or None)
        if cfg is not None:
            names |= {f.name for f in dataclasses.fields(cfg)}
    return frozenset(names)


def _check_parameters(spec: NodeSpec, name: str, where: Path, *, estimator: str,
                      preset: str, model: str | None) -> None:
    """Refuse a graph file's parameter that the node does not declare (a typo)."""
    known = declared_parameters(spec.executable, estimator=estimator, preset=preset,
                                model=model)
    if known is None:
        return
    unknown = sorted(set(spec.parameters) - known)
    if unknown:
        raise ConfigError(f"{where}: node {shorten(name)} ({Path(spec.executable).name}) has no "
                          f"parameter {shorten(unknown[0])} (expected one of: "
                          f"{', '.join(sorted(known))})")


def recorded_topics(cfg: RunConfig, mode: str) -> list[str]:
    """The contract topics a run of ``cfg`` produces (what ``--record`` keeps).

    Not /clock: in lockstep it equals the sample stamps (a player makes it again from
    bag time), and each extra delivery per sample costs the graph speed.
    """
    out = [topics.RUN_INFO, topics.REFERENCE, topics.MEASUREMENT, topics.STATE,
           topics.COMMAND, topics.EVENTS, *(topics.estimate_topic(e) for e in cfg.estimators)]
    if mode == "realtime":
        out.append("/diagnostics")
    return out


def _scenario_param(name: str) -> str:
    """A scenario file as an absolute path (nodes start in other folders), else the name."""
    p = Path(name)
    return str(p.resolve()) if (p.suffix in (".yaml", ".yml") or p.exists()) else name


def _role_params(role: str, cfg: RunConfig, *, scenario: str, mode: str, rate: float,
                 keep_running: bool, estimator: str, record: str | None,
                 storage: str) -> dict[str, Any]:
    """The parameters of the run that a node of ``role`` takes."""
    Ts = cfg.plant.Ts
    sim_time = {"use_sim_time": mode == "lockstep"}
    if role == "plant":
        # In lockstep the recorder is part of the loop: the plant waits for it.
        window = RECORDER_WINDOW if record and mode == "lockstep" else 0
        return {"scenario": scenario, "preset": cfg.preset, "mode": mode, "rate": rate,
                "keep_running": keep_running, "recorder_window": window,
                **to_dict(cfg.plant)}
    if role == "reference":
        return {"scenario": scenario, "Ts": Ts, "mode": mode, **sim_time}
    if role == "controller":
        return {"scenario": scenario, "feedback": cfg.feedback, "mode": mode,
                **to_dict(cfg.controller), **sim_time}
    if role == "estimator":
        return {"estimator": estimator, "model": cfg.models.get(estimator, ""),
                "preset": cfg.preset, "Ts": Ts, "mode": mode, **sim_time}
    if role == "recorder":
        return {"output": str(Path(record).resolve()) if record else "",
                "topics": recorded_topics(cfg, mode), "storage": storage,
                "topic_prefixes": [topics.ESTIMATE_PREFIX], **sim_time}
    return dict(sim_time)


def _endpoints(role: str, cfg: RunConfig, mode: str, estimator: str,
               remap: Mapping[str, str]) -> tuple[list[str], list[str]]:
    """Topics a node of ``role`` publishes and subscribes once it is up."""
    lock = mode == "lockstep"
    pubs: list[str] = []
    subs: list[str] = []
    if role == "plant":
        pubs = [topics.MEASUREMENT, topics.STATE] + ([topics.CLOCK] if lock else [])
        subs = [topics.COMMAND]
    elif role == "reference":
        pubs = [topics.REFERENCE]
        subs = [topics.CLOCK if lock else topics.MEASUREMENT]
    elif role == "controller":
        pubs = [topics.COMMAND]
        subs = [topics.REFERENCE, topics.MEASUREMENT]
        if cfg.feedback == "true":
            subs.append(topics.STATE)
        elif cfg.feedback != "none":
            subs.append(topics.estimate_topic(cfg.feedback))
    elif role == "estimator":
        pubs = [topics.estimate_topic(estimator)]
        subs = [topics.MEASUREMENT]
    elif role == "recorder":
        subs = recorded_topics(cfg, mode)
    return [remap.get(t, t) for t in pubs], [remap.get(t, t) for t in subs]


def plan(graph: GraphSpec, cfg: RunConfig, *, scenario: str, mode: str = "lockstep",
         rate: float = 0.0, keep_running: bool = False, record: str | None = None,
         storage: str = "mcap") -> list[NodeLaunch]:
    """The processes of one run: every node of the graph, estimators once per estimator.

    ``scenario`` is what the nodes load: a built-in name or a scenario file.
    """
    if mode not in MODES:
        raise ConfigError(f"mode {shorten(mode)} (expected one of: {', '.join(MODES)})")
    scenario = _scenario_param(scenario)
    out: list[NodeLaunch] = []
    for spec in graph.nodes:
        if spec.role == "recorder" and not record:
            continue
        instances = [""]
        if spec.role == "estimator":
            instances = list(cfg.estimators)
        for est in instances:
            name = spec.name
            if est:
                name = (name.replace("{estimator}", est) if "{estimator}" in name else
                        (f"{name}_{est}" if len(instances) > 1 else name))
            params = _role_params(spec.role, cfg, scenario=scenario, mode=mode, rate=rate,
                                  keep_running=keep_running, estimator=est, record=record,
                                  storage=storage)
            _check_parameters(spec, name, graph.path, estimator=est, preset=cfg.preset,
                              model=cfg.models.get(est))
            params.update(spec.parameters)
            pubs, subs = _endpoints(spec.role, cfg, mode, est, spec.remap)
            # Only the fed-back estimator is on the lockstep's critical path: it may share
            # the controller's process while the others keep theirs.
            process = (spec.feedback_process if est and est == cfg.feedback
                       and spec.feedback_process else spec.process)
            out.append(NodeLaunch(name, spec.namespace or graph.namespace, spec.role,
                                  spec.executable, params, dict(spec.remap), spec.args,
                                  pubs, subs, process, spec.required, spec.respawn))
    names = [n.fqn for n in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{graph.path}: node name {dup[0]} is used twice")
    if record and not any(n.role == "recorder" for n in out):
        raise ConfigError(f"{graph.path}: --record needs a node with role recorder")
    return out
