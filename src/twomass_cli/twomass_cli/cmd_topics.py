"""``twomass node|topic|param``: the ros2cli commands a user of the graph needs, on rclpy.

ros2cli cannot be installed here (docs/platform.md), so these stand in for
``ros2 node list``, ``ros2 topic list|echo|hz`` and ``ros2 param list|get|set``.
"""

from __future__ import annotations

import argparse
import importlib
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from twomass_cli.examples import example

__all__ = ["message_to_plain", "register"]

_HIDDEN_NODE_PREFIXES = ("twomass_cli_", "twomass_launch_", "_ros2cli")


@contextmanager
def _session(wait: float, settle: bool = False) -> Iterator[tuple[Any, Any]]:
    """A short-lived node of this process (``settle``: until discovery is still)."""
    from twomass_nodes.session import graph_view, session

    with session(wait, settle=graph_view if settle else None) as (node, ex):
        yield node, ex


def _fqn(name: str, ns: str) -> str:
    return f"{ns.rstrip('/')}/{name}"


def message_to_plain(msg: Any) -> Any:
    """A ROS message as plain dicts, lists and numbers (for printing)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: message_to_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("ndarray", "array"):
        return [message_to_plain(v) for v in msg]
    if isinstance(msg, float):
        return msg
    if hasattr(msg, "item"):
        return msg.item()
    return msg


def _message_class(msgtype: str) -> Any:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _publishers(node: Any, ex: Any, topic: str, timeout: float) -> tuple[str, list[Any]]:
    """Type and publishers of ``topic``, waiting up to ``timeout`` s for one to appear."""
    from twomass_common.errors import ConfigError
    from twomass_nodes.executor import spin_until

    spin_until(ex, lambda: bool(node.get_publishers_info_by_topic(topic)), timeout)
    infos = node.get_publishers_info_by_topic(topic)
    if not infos:
        have = sorted(t for t, _ in node.get_topic_names_and_types())
        raise ConfigError(f"no publisher of {topic} within {timeout:g} s (topics: "
                          f"{', '.join(have) or 'none'})")
    return infos[0].topic_type, infos


def _qos_for(infos: list[Any], *, latched: bool) -> Any:
    """A subscription QoS every publisher matches; history only for a latched topic."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    rel = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    dur = latched and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for i in infos)
    return QoSProfile(depth=100,
                      reliability=ReliabilityPolicy.RELIABLE if rel
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if dur
                      else DurabilityPolicy.VOLATILE)


def _check_topic(name: str) -> str:
    """``name`` as an absolute topic name; an invalid ROS name is a one-line ConfigError."""
    from rclpy.exceptions import NameValidationException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    from twomass_common.errors import ConfigError

    full = name if name.startswith("/") else f"/{name}"
    try:
        validate_full_topic_name(full)
    except NameValidationException as exc:
        raise ConfigError(f"topic {name!r} is not a valid ROS topic name ({_why(exc)}; "
                          "expected e.g. /twomass/measurement)") from None
    return full


def _check_node(name: str) -> str:
    """``name`` as a fully qualified node name; an invalid one is a one-line ConfigError."""
    from rclpy.exceptions import NameValidationException
    from rclpy.validate_namespace import validate_namespace
    from rclpy.validate_node_name import validate_node_name

    from twomass_common.errors import ConfigError

    full = name if name.startswith("/") else f"/{name}"
    ns, _, base = full.rpartition("/")
    try:
        validate_namespace(ns or "/")
        validate_node_name(base)
    except NameValidationException as exc:
        raise ConfigError(f"node {name!r} is not a valid ROS node name ({_why(exc)}; "
                          "expected e.g. /controller)") from None
    return full


def _check_parameter(name: str) -> str:
    """A parameter name as ROS allows it; else a one-line ConfigError."""
    from twomass_common.errors import ConfigError

    if not name or name.startswith(".") or name.endswith(".") or ".." in name \
            or any(c.isspace() for c in name):
        raise ConfigError(f"parameter name {name!r} is not valid (expected e.g. w0 or "
                          "feedback)")
    return name


def _check_numbers(args: argparse.Namespace) -> None:
    """--wait, --timeout, --duration finite and >= 0, --count >= 1; else one line."""
    from twomass_common.errors import ConfigError

    for opt in ("wait", "timeout", "duration"):
        v = getattr(args, opt, None)
        if v is not None and not (math.isfinite(v) and 0 <= v <= 86400):
            raise ConfigError(f"--{opt} {v}: expected seconds from 0 to 86400")
    count = getattr(args, "count", None)
    if count is not None and count < 1:
        raise ConfigError(f"--count {count}: expected at least 1")


def _why(exc: BaseException) -> str:
    """rclpy's reason for refusing a name, on one line and without the caret marker."""
    text = " ".join(str(exc).split())
    return text.split(", at /")[0].removesuffix("^").strip().rstrip(":")


# -- node / topic ---------------------------------------------------------------------

def _node_list(args: argparse.Namespace) -> int:
    _check_numbers(args)
    with _session(args.wait, settle=True) as (node, _ex):
        names = sorted(_fqn(n, ns) for n, ns in node.get_node_names_and_namespaces()
                       if not n.startswith(_HIDDEN_NODE_PREFIXES))
    for n in names:
        print(n)
    return 0


def _topic_list(args: argparse.Namespace) -> int:
    _check_numbers(args)
    with _session(args.wait, settle=True) as (node, _ex):
        found = sorted(node.get_topic_names_and_types())
        rows = [(t, ", ".join(types), node.count_publishers(t), node.count_subscribers(t))
                for t, types in found]
    for topic, types, npub, nsub in rows:
        print(f"{topic} [{types}] {npub} pub, {nsub} sub" if args.verbose else topic)
    return 0


def _skip_history(node: Any, ex: Any, sub: Any, timeout: float) -> None:
    """Wait until ``sub`` is matched, then let the history handed to it go by.

    Sample topics keep a second of history (twomass_nodes.qos) that Fast DDS hands
    even to a volatile reader; echo and hz are about live messages.
    """
    from twomass_nodes.executor import spin_until

    spin_until(ex, lambda: sub.get_publisher_count() > 0, timeout)
    spin_until(ex, lambda: False, 0.3)


def _echo(args: argparse.Namespace) -> int:
    import yaml

    from twomass_nodes.executor import spin_until

    _check_numbers(args)
    args.topic = _check_topic(args.topic)

    with _session(args.wait) as (node, ex):
        msgtype, infos = _publishers(node, ex, args.topic, args.timeout)
        got: list[Any] = []
        live = [False]

        def on_msg(msg: Any) -> None:
            if live[0] and len(got) < args.count:
                got.append(msg)
                print(yaml.safe_dump(message_to_plain(msg), default_flow_style=None,
                                     sort_keys=False).rstrip() + "\n---", flush=True)

        # A latched one-message topic (such as /twomass/run_info) is all history.
        latched = all(i.qos_profile.depth <= 1 for i in infos)
        sub = node.create_subscription(_message_class(msgtype), args.topic, on_msg,
                                       _qos_for(infos, latched=latched))
        if latched:
            live[0] = True
        else:
            _skip_history(node, ex, sub, args.timeout)
            live[0] = True
        spin_until(ex, lambda: len(got) >= args.count, args.timeout)
    if not got:
        from twomass_common.errors import ConfigError
        raise ConfigError(f"no message on {args.topic} within {args.timeout:g} s")
    return 0


def _hz(args: argparse.Namespace) -> int:
    import numpy as np

    from twomass_nodes.executor import spin_until

    _check_numbers(args)
    args.topic = _check_topic(args.topic)

    with _session(args.wait) as (node, ex):
        msgtype, infos = _publishers(node, ex, args.topic, args.timeout)
        arrivals: list[float] = []
        sub = node.create_subscription(_message_class(msgtype), args.topic,
                                       lambda _raw: arrivals.append(time.perf_counter()),
                                       _qos_for(infos, latched=False), raw=True)
        _skip_history(node, ex, sub, args.timeout)
        arrivals.clear()
        spin_until(ex, lambda: False, args.duration)
    n = len(arrivals)
    if n < 2:
        print(f"{args.topic}: {n} message(s) in {args.duration:g} s")
        return 0
    p = np.diff(np.array(arrivals))
    rate = (n - 1) / (arrivals[-1] - arrivals[0])
    print(f"{args.topic}: average rate {rate:.1f} Hz over {n} messages; period min "
          f"{p.min() * 1e3:.3f} ms, max {p.max() * 1e3:.3f} ms, std {p.std() * 1e3:.3f} ms")
    return 0


# -- param ----------------------------------------------------------------------------

def _param_list(args: argparse.Namespace) -> int:
    from twomass_nodes.paramclient import list_parameters

    _check_numbers(args)
    args.node = _check_node(args.node)
    with _session(args.wait) as (node, ex):
        names = list_parameters(node, ex, args.node, args.timeout)
    for n in names:
        print(n)
    return 0


def _param_get(args: argparse.Namespace) -> int:
    from twomass_nodes.paramclient import get_parameters, value_text

    _check_numbers(args)
    args.node, args.name = _check_node(args.node), _check_parameter(args.name)
    with _session(args.wait) as (node, ex):
        value = get_parameters(node, ex, args.node, [args.name], args.timeout)[args.name]
    print(value_text(value) if not (isinstance(value, float) and math.isfinite(value))
          else repr(value))
    return 0


def _param_set(args: argparse.Namespace) -> int:
    from twomass_nodes.paramclient import set_parameter, value_text

    _check_numbers(args)
    args.node, args.name = _check_node(args.node), _check_parameter(args.name)
    with _session(args.wait) as (node, ex):
        value = set_parameter(node, ex, args.node, args.name, args.value, args.timeout)
    print(f"set {args.node} {args.name} = {value_text(value)}")
    return 0


def _common(p: argparse.ArgumentParser, *, timeout: bool = False) -> None:
    if not timeout:
        p.add_argument("--wait", type=float, default=2.0, metavar="S",
                       help="seconds of discovery at least, then until nothing new appears "
                       "for 1 s (default 2)")
    else:
        p.set_defaults(wait=0.0)
        p.add_argument("--timeout", type=float, default=5.0, metavar="S",
                       help="seconds to wait for a publisher, message or answer (default 5)")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``node``, ``topic`` and ``param``."""
    node_p = sub.add_parser("node", help="nodes of the running graph (ros2 node)")
    example(node_p, "twomass node list")
    node_sub = node_p.add_subparsers(dest="what", metavar="ACTION", required=True)
    p = node_sub.add_parser("list", help="list the running nodes")
    _common(p)
    example(p, "twomass node list")
    p.set_defaults(func=_node_list)

    topic_p = sub.add_parser("topic", help="topics of the running graph (ros2 topic)")
    example(topic_p, "twomass topic list -v", "twomass topic hz /twomass/measurement")
    topic_sub = topic_p.add_subparsers(dest="what", metavar="ACTION", required=True)
    p = topic_sub.add_parser("list", help="list the topics")
    _common(p)
    p.add_argument("-v", "--verbose", action="store_true",
                   help="with type and publisher/subscriber counts")
    example(p, "twomass topic list", "twomass topic list -v")
    p.set_defaults(func=_topic_list)
    p = topic_sub.add_parser("echo", help="print messages of a topic")
    _common(p, timeout=True)
    p.add_argument("topic")
    p.add_argument("--count", type=int, default=1, metavar="N",
                   help="messages to print before exiting (default 1)")
    example(p, "twomass topic echo /twomass/command --count 3")
    p.set_defaults(func=_echo)
    p = topic_sub.add_parser("hz", help="measure the rate of a topic")
    _common(p, timeout=True)
    p.add_argument("topic")
    p.add_argument("--duration", type=float, default=2.0, metavar="S",
                   help="seconds to measure (default 2)")
    example(p, "twomass topic hz /twomass/measurement --duration 5")
    p.set_defaults(func=_hz)

    param_p = sub.add_parser("param", help="parameters of a running node (ros2 param)")
    example(param_p, "twomass param get /controller feedback",
            "twomass param set /controller feedback kalman")
    param_sub = param_p.add_subparsers(dest="what", metavar="ACTION", required=True)
    p = param_sub.add_parser("list", help="list a node's parameters")
    _common(p, timeout=True)
    p.add_argument("node", help="node name, e.g. /controller")
    example(p, "twomass param list /controller")
    p.set_defaults(func=_param_list)
    p = param_sub.add_parser("get", help="print a parameter's value")
    _common(p, timeout=True)
    p.add_argument("node")
    p.add_argument("name")
    example(p, "twomass param get /controller w0")
    p.set_defaults(func=_param_get)
    p = param_sub.add_parser("set", help="set a parameter (checked by the node)")
    _common(p, timeout=True)
    p.add_argument("node")
    p.add_argument("name")
    p.add_argument("value", help="YAML value, e.g. 0.5, true, nn_ff")
    example(p, "twomass param set /controller feedback kalman   # swap the fed-back estimator",
            "twomass param set /controller feedback_timeout 0.05")
    p.set_defaults(func=_param_set)
