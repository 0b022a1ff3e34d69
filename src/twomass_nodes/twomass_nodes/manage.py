"""Managing the estimators of a running graph: what ``twomass estimator`` and ``use`` do.

Everything goes through standard interfaces, so any ROS tool could do the same: the
lifecycle services of the estimator nodes, their ``~/describe`` service (JSON in a
std_srvs/Trigger answer), the controller's ``feedback`` parameter, and the latched
/twomass/run_info record for the settings of the run.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from dataclasses import dataclass
from typing import Any

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from twomass_common import topics
from twomass_common.errors import ConfigError
from twomass_nodes.executor import spin_until
from twomass_nodes.paramclient import ask, get_parameters, set_parameter
from twomass_nodes.prestart import node_name_of
from twomass_nodes.qos import LATCHED_QOS, SAMPLE_DEPTH

__all__ = ["EstimatorInfo", "change_state", "controller_fqn", "describe_all", "find",
           "node_name_of", "run_info", "use", "wait_for_estimate"]

SERVICE_WAIT = 5.0  # s for a node's services to appear
ANSWER_WAIT = 10.0  # s for a service to appear and answer
USE_SETTLE = 0.3  # s `use` watches the commands after the switch for a fall-back
LIVENESS_WAIT = 2.0  # s for a node seen in discovery to answer before it counts as gone
# A fresh process learns the graph over several discovery rounds: a node can be seen
# before its services are. A listing waits until the graph it sees stays the same this
# long (at most DISCOVERY_MAX), so it does not miss a node that has been up for a while.
# Estimators it knows of are waited for by name first (_await_expected).
DISCOVERY_QUIET = 0.5  # s
DISCOVERY_MAX = 5.0  # s
# s a listing waits for an estimator it knows runs: better late than a list without it
# (5 s ran out behind a busy suite).
EXPECTED_WAIT = 15.0


@dataclass
class EstimatorInfo:
    """One estimator of the running graph, as ``twomass estimator list`` shows it."""

    node: str  # fully qualified node name; "" for a publisher that is not ours
    name: str
    implementation: str
    state: str
    model: str
    samples: int | None
    fed_back: bool
    last_error: str = ""

    def as_json(self) -> dict[str, Any]:
        """The JSON record of ``twomass estimator list --json``."""
        return {"name": self.name, "node": self.node, "implementation": self.implementation,
                "state": self.state, "model": self.model, "samples": self.samples,
                "fed_back": self.fed_back}


def _fqn(name: str, ns: str) -> str:
    return f"{ns.rstrip('/')}/{name}" if ns not in ("", "/") else f"/{name}"


def _call(node: Node, ex: Executor, srv_type: Any, service: str, request: Any,
          timeout: float = ANSWER_WAIT, *, again: bool = True) -> Any:
    """Call ``service`` and return the answer; a missing or silent service is a ConfigError.

    A question (``again``) is asked again every ``ASK_AGAIN`` s until an answer comes or
    ``timeout`` runs out: a fresh client's request can reach a server that has not matched
    the client's reader of the answers yet, and that answer is lost. Discovery can take
    seconds on a busy machine, and a killed node that stands in discovery until its lease
    ends makes the service look ready at once. A transition is asked once only
    (``again=False``, see change_state).
    """
    client = node.create_client(srv_type, service)
    try:
        deadline = time.monotonic() + timeout
        # Discovery runs on DDS's own threads: waiting needs no spinning.
        if not client.wait_for_service(timeout_sec=timeout):
            raise ConfigError(f"service {service} not found within {timeout:g} s")
        answer = ask(ex, lambda: client.call_async(request), deadline - time.monotonic(),
                     again=again)
    finally:
        node.destroy_client(client)
    if answer is None:
        raise ConfigError(f"{service}: no answer within {timeout:g} s")
    return answer.result()


def controller_fqn(node: Node, ex: Executor, timeout: float = SERVICE_WAIT) -> str:
    """The controller's node name; a ConfigError if no graph runs on this domain."""
    names: list[str] = []

    def found() -> bool:
        names[:] = [_fqn(n, ns) for n, ns in node.get_node_names_and_namespaces()
                    if n == "controller"]
        return bool(names)

    if not spin_until(ex, found, timeout):  # discovery is slow on a busy machine
        dom = os.environ.get("ROS_DOMAIN_ID", "0")
        raise ConfigError(f"no controller on ROS_DOMAIN_ID={dom}: start a graph first "
                          "(twomass launch --keep-running ...)")
    return sorted(names)[0]


def _graph_seen(node: Node) -> tuple[object, ...]:
    """What discovery shows now: every node with its services, and every topic."""
    nodes = []
    for name, ns in sorted(node.get_node_names_and_namespaces()):
        try:
            services = sorted(s for s, _ in node.get_service_names_and_types_by_node(name, ns))
        except Exception:  # gone between the two calls
            services = []
        nodes.append((name, ns, tuple(services)))
    return tuple(nodes), tuple(sorted(t for t, _ in node.get_topic_names_and_types()))


def settle_discovery(node: Node, ex: Executor) -> None:
    """Spin until discovery shows the same graph for ``DISCOVERY_QUIET`` s."""
    last, since = _graph_seen(node), time.monotonic()

    def quiet() -> bool:
        nonlocal last, since
        now = _graph_seen(node)
        if now != last:
            last, since = now, time.monotonic()
        return time.monotonic() - since >= DISCOVERY_QUIET

    spin_until(ex, quiet, DISCOVERY_MAX)


def _managed_nodes(node: Node) -> list[str]:
    """Nodes that offer ``~/describe`` (twomass estimator nodes)."""
    out = []
    for name, ns in node.get_node_names_and_namespaces():
        fqn = _fqn(name, ns)
        try:
            services = node.get_service_names_and_types_by_node(name, ns)
        except Exception:
            continue
        if any(s == f"{fqn}/describe" for s, _ in services):
            out.append(fqn)
    return sorted(out)


def describe(node: Node, ex: Executor, fqn: str) -> dict[str, Any]:
    """The ``~/describe`` record of one estimator node."""
    res = _call(node, ex, Trigger, f"{fqn}/describe", Trigger.Request())
    try:
        info = json.loads(res.message)
    except ValueError:
        raise ConfigError(f"{fqn}/describe: not a JSON record") from None
    return info if isinstance(info, dict) else {}


def answers(node: Node, ex: Executor, fqn: str, timeout: float = LIVENESS_WAIT) -> bool:
    """Whether the estimator node ``fqn`` answers ``~/describe``: a node that died a moment
    ago still stands in discovery for a while, but answers nothing."""
    try:
        _call(node, ex, Trigger, f"{fqn}/describe", Trigger.Request(), timeout)
    except ConfigError:
        return False
    return True


def _await_expected(node: Node, ex: Executor) -> None:
    """Spin until discovery shows the estimators this machine knows of: the graph's own
    (its run_info) and those `twomass estimator start` runs here (their locks). A fresh
    process meets the other participants over several announcement rounds, up to 2.5 s
    apart on an idle machine, so no quiet spell alone says that it has met them all."""
    from twomass_nodes import locks

    try:
        graph = [str(e) for e in run_info(node, ex, timeout=2.0).get("estimators", [])]
    except (ConfigError, ValueError):
        graph = []
    dom = os.environ.get("ROS_DOMAIN_ID", "0")
    wanted = {"/" + node_name_of(e) for e in (*graph, *locks.started_estimators(dom))}
    spin_until(ex, lambda: wanted <= set(_managed_nodes(node)), EXPECTED_WAIT)


def describe_all(node: Node, ex: Executor) -> list[EstimatorInfo]:
    """Every estimator of the running graph, and any other publisher of an estimate."""
    ctrl = controller_fqn(node, ex)
    _await_expected(node, ex)
    settle_discovery(node, ex)
    feedback = str(get_parameters(node, ex, ctrl, ["feedback"])["feedback"])
    out: list[EstimatorInfo] = []
    seen: set[str] = set()
    for fqn in _managed_nodes(node):
        d = describe(node, ex, fqn)
        name = str(d.get("name", ""))
        seen.add(name)
        out.append(EstimatorInfo(fqn, name, str(d.get("implementation", "")),
                                 str(d.get("state", "")), str(d.get("model", "")),
                                 int(d.get("samples", 0)), name == feedback,
                                 str(d.get("last_error", ""))))
    # A node in any language may publish the estimate contract: it can be fed back too.
    for topic, _ in node.get_topic_names_and_types():
        name = topics.estimator_of(topic) or ""
        if name and name not in seen and node.count_publishers(topic) > 0:
            pubs = node.get_publishers_info_by_topic(topic)
            who = ", ".join(sorted(_fqn(p.node_name, p.node_namespace) for p in pubs))
            out.append(EstimatorInfo(who, name, "external node", "unmanaged", "", None,
                                     name == feedback))
    return sorted(out, key=lambda e: e.name)


def find(node: Node, ex: Executor, name: str) -> str:
    """The node of estimator ``name``; a ConfigError listing the running ones."""
    hit: list[str] = []

    def found() -> bool:
        hit[:] = [f for f in _managed_nodes(node) if describe(node, ex, f).get("name") == name]
        return bool(hit)

    # Discovery of services trickles in on a busy machine.
    if spin_until(ex, found, SERVICE_WAIT):
        return hit[0]
    have = [e.name for e in describe_all(node, ex)]
    raise ConfigError(f"no estimator {name!r} in the running graph (running: "
                      f"{', '.join(have) or 'none'}; start it with 'twomass estimator start "
                      f"{name}')")


def state_of(node: Node, ex: Executor, fqn: str) -> str:
    """Lifecycle state label of ``fqn`` (unconfigured, inactive, active, finalized)."""
    return str(_call(node, ex, GetState, f"{fqn}/get_state",
                     GetState.Request()).current_state.label)


# The state each transition ends in (rclpy's lifecycle labels).
_GOAL = {"configure": "inactive", "activate": "active", "deactivate": "inactive",
         "cleanup": "unconfigured", "shutdown": "finalized"}


def change_state(node: Node, ex: Executor, fqn: str, transition: str) -> bool:
    """Request one lifecycle transition by label; whether the node made it.

    A lost answer (see _call) is not asked again, which would request the transition
    twice: the node's state says whether it was made. A node gone after a shutdown
    made it.
    """
    req = ChangeState.Request(transition=Transition(label=transition))
    try:
        return bool(_call(node, ex, ChangeState, f"{fqn}/change_state", req,
                          again=False).success)
    except ConfigError:
        try:
            state = state_of(node, ex, fqn)
        except ConfigError:
            if transition == "shutdown":
                return True
            raise
        if state == _GOAL.get(transition):
            return True
        raise


def run_info(node: Node, ex: Executor, timeout: float = SERVICE_WAIT) -> dict[str, Any]:
    """The running graph's /twomass/run_info record."""
    got: list[str] = []
    def on_info(m: Any) -> None:
        got.append(m.data)

    sub = node.create_subscription(String, topics.RUN_INFO, on_info, LATCHED_QOS)
    try:
        spin_until(ex, lambda: bool(got), timeout)
    finally:
        node.destroy_subscription(sub)
    if not got:
        dom = os.environ.get("ROS_DOMAIN_ID", "0")
        raise ConfigError(f"no run on ROS_DOMAIN_ID={dom} ({topics.RUN_INFO} not seen within "
                          f"{timeout:g} s): start one with 'twomass launch --keep-running'")
    info = json.loads(got[-1])
    return info if isinstance(info, dict) else {}


def wait_for_estimate(node: Node, ex: Executor, name: str, proc: subprocess.Popen[bytes] | None,
                      timeout: float) -> float | None:
    """Wait for the first estimate of ``name`` published from now on; its stamp [s].

    None if ``proc`` ended first (the caller reads why from its log).
    """
    got: list[float] = []
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    def on_estimate(m: Any) -> None:
        got.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)

    sub = node.create_subscription(JointState, topics.estimate_topic(name), on_estimate, qos)
    try:
        ended = (lambda: False) if proc is None else (lambda: proc.poll() is not None)
        spin_until(ex, lambda: bool(got) or ended(), timeout)
        if not got:
            if ended():
                return None
            raise ConfigError(f"estimator {name}: no estimate within {timeout:g} s")
    finally:
        node.destroy_subscription(sub)
    return got[0]


def use(node: Node, ex: Executor, source: str, timeout: float = 10.0) -> float:
    """Feed ``source`` back; returns the stamp [s] of the first command that used it."""
    ctrl = controller_fqn(node, ex)
    if source not in ("true", "none"):
        managed = {describe(node, ex, f).get("name"): f for f in _managed_nodes(node)}
        if source in managed and (state := state_of(node, ex, managed[source])) != "active":
            raise ConfigError(f"estimator {source} is {state}, it publishes nothing: "
                              f"'twomass estimator reload {source} --model FILE' or a "
                              "lifecycle activate first")
    got: list[float] = []
    left: list[tuple[float, str]] = []  # a command of another source after the switch
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SAMPLE_DEPTH,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)

    def on_command(m: Any) -> None:
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if m.header.frame_id == source:
            got.append(t)
        elif got and not left:
            left.append((t, m.header.frame_id))

    sub = node.create_subscription(JointState, topics.COMMAND, on_command, qos)
    try:
        _set_feedback(node, ex, ctrl, source)
        if not spin_until(ex, lambda: bool(got), timeout):
            last = _last_event(node, ex)
            why = f"; the controller's last event: {last}" if last else " (is the run going?)"
            raise ConfigError(f"{ctrl} accepted feedback {source} but no command used it "
                              f"within {timeout:g} s{why}")
        # A source that fails at once (the controller falls back in the next samples)
        # is no switch: look a moment longer before saying it is in use.
        spin_until(ex, lambda: bool(left), USE_SETTLE)
        if left:
            t, frame = left[0]
            last = _last_event(node, ex)
            raise ConfigError(f"{ctrl} fed {source} back from t = {got[0]:.3f} s but fell "
                              f"back to {frame} at t = {t:.3f} s"
                              + (f": {last}" if last else ""))
    finally:
        node.destroy_subscription(sub)
    return got[0]


def _set_feedback(node: Node, ex: Executor, ctrl: str, source: str) -> None:
    """Ask the controller to feed ``source`` back. An estimator started a moment ago may
    not be in the controller's discovery yet (it is in ours): a refusal for that alone
    is asked again for up to DISCOVERY_MAX."""
    end = time.monotonic() + DISCOVERY_MAX
    while True:
        try:
            set_parameter(node, ex, ctrl, "feedback", source)
            return
        except ConfigError as exc:
            if "no node publishes" not in str(exc) or time.monotonic() > end:
                raise
            spin_until(ex, lambda: False, 0.2)


def _last_event(node: Node, ex: Executor) -> str:
    """The controller's newest record on the latched /twomass/events, as text."""
    from twomass_nodes.qos import EVENTS_QOS

    got: list[dict[str, Any]] = []

    def on_event(m: Any) -> None:
        try:
            rec = json.loads(m.data)
        except ValueError:
            return
        if isinstance(rec, dict) and rec.get("event", "").startswith(("feedback", "switch")):
            got.append(rec)

    sub = node.create_subscription(String, topics.EVENTS, on_event, EVENTS_QOS)
    try:
        spin_until(ex, lambda: False, 1.0)  # the latched history arrives within it
    finally:
        node.destroy_subscription(sub)
    if not got:
        return ""
    e = got[-1]
    return f"{e.get('event')} {e.get('from')} -> {e.get('to')} at t = {e.get('t')} s " \
           f"({e.get('reason')})"
