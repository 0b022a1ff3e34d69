"""Get and set parameters of a running node (what ``ros2 param`` does), on rclpy alone."""

from __future__ import annotations

import time
import weakref
from collections.abc import Callable
from typing import Any

import yaml
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future

from twomass_common.errors import ConfigError
from twomass_common.loading import StrictLoadError, parse_yaml, shorten
from twomass_nodes.executor import spin_until

__all__ = ["ask", "get_parameters", "list_parameters", "parameter_client", "parse_value",
           "set_again", "set_parameter", "value_text", "wait_for"]

ASK_AGAIN = 1.0  # s after which an unanswered question is asked again


def wait_for(executor: Executor, future: Future, timeout: float, what: str) -> Any:
    """Spin until ``future`` is done; a timeout is a ConfigError naming ``what``."""
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    if not future.done():
        raise ConfigError(f"{what}: no answer within {timeout:g} s")
    return future.result()


# A node that lives long (the viewer's) asks the same nodes again and again: one client
# per target and node, not six new service clients per call.
_CLIENTS: weakref.WeakKeyDictionary[Node, dict[str, AsyncParameterClient]] = \
    weakref.WeakKeyDictionary()


def parameter_client(node: Node, target: str, timeout: float) -> AsyncParameterClient:
    """A parameter client of ``target`` whose services are up (a ConfigError if none)."""
    clients = _CLIENTS.setdefault(node, {})
    client = clients.get(target)
    if client is None:
        client = clients[target] = AsyncParameterClient(node, target)
    # Discovery runs on DDS's own threads: waiting needs no spinning.
    if not client.wait_for_services(timeout_sec=timeout):
        raise ConfigError(f"node {target!r} not found (no parameter services within "
                          f"{timeout:g} s; see 'twomass node list')")
    return client


def list_parameters(node: Node, executor: Executor, target: str,
                    timeout: float = 5.0) -> list[str]:
    """Names of every parameter of node ``target``."""
    client = parameter_client(node, target, timeout)
    res = wait_for(executor, client.list_parameters([], 0), timeout, f"{target} list")
    return sorted(res.result.names)


def get_parameters(node: Node, executor: Executor, target: str, names: list[str],
                   timeout: float = 5.0, *,
                   client: AsyncParameterClient | None = None) -> dict[str, Any]:
    """Values of ``names`` on node ``target``; an undeclared name is a ConfigError."""
    client = client or parameter_client(node, target, timeout)
    res = wait_for(executor, client.get_parameters(names), timeout, f"{target} get")
    if len(res.values) != len(names):
        # rclpy answers with no values at all when one of the names is not declared.
        have = list_parameters(node, executor, target, timeout)
        missing = [n for n in names if n not in have] or names
        raise ConfigError(f"node {target!r} has no parameter {missing[0]!r} (expected one "
                          f"of: {', '.join(have)})")
    out: dict[str, Any] = {}
    for name, value in zip(names, res.values, strict=True):
        if value.type == ParameterType.PARAMETER_NOT_SET:
            raise ConfigError(f"node {target!r} has no parameter {name!r}")
        out[name] = parameter_value_to_python(value)
    return out


def parse_value(text: str, like: Any) -> Any:
    """A command-line value as YAML, converted to the type of the current value ``like``.

    The strict loader, as for every file: an alias bomb or a huge integer is refused in one
    line, not expanded; text that is no YAML at all is taken as a string.
    """
    try:
        value = parse_yaml(text)
    except StrictLoadError as exc:
        raise ConfigError(f"parameter value {shorten(text)}: {exc}") from None
    except yaml.YAMLError:
        value = text
    if value is None:
        value = text
    if isinstance(value, int) and not isinstance(value, bool) and \
            not -2**63 <= value < 2**63:
        raise ConfigError(f"parameter value {shorten(text)}: integer out of the 64-bit "
                          "range a ROS parameter holds")
    if isinstance(like, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(like, str) and not isinstance(value, str):
        return text
    return value


def set_parameter(node: Node, executor: Executor, target: str, name: str, text: str,
                  timeout: float = 5.0) -> Any:
    """Set ``name`` on ``target`` from its text form; a refusal is a ConfigError with why."""
    client = parameter_client(node, target, timeout)
    current = get_parameters(node, executor, target, [name], timeout, client=client)[name]
    value = parse_value(text, current)
    try:
        prm = Parameter(name, value=value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} = {text!r}: not a parameter value") from None
    res = wait_for(executor, client.set_parameters([prm]), timeout, f"{target} set")
    result = res.results[0]
    if not result.successful:
        raise ConfigError(f"{target} refused {name} = {text}: {result.reason}")
    return value


def ask(executor: Executor, send: Callable[[], Future], timeout: float, *,
        again: bool = True) -> Future | None:
    """The first answered of the requests ``send()`` makes, or None after ``timeout``.

    With ``again`` the request is sent again every ``ASK_AGAIN`` s until one is answered:
    a fresh client's request can reach a server that has not matched the client's reader
    of the answers yet, and that answer is lost; asked once, the caller would wait out
    its whole timeout. ``again`` only for a request that is the same when done twice.
    """
    deadline = time.monotonic() + timeout
    asked: list[Future] = []
    while True:
        asked.append(send())
        left = deadline - time.monotonic()
        wait = min(left, ASK_AGAIN) if again else left
        if spin_until(executor, lambda: any(f.done() for f in asked), max(wait, 0.0)):
            return next(f for f in asked if f.done())
        if not again or time.monotonic() >= deadline:
            return None


def set_again(node: Node, executor: Executor, target: str, prm: Parameter,
              timeout: float) -> None:
    """Set ``prm`` on ``target``, asked again until it answers (``ask``): for a set that
    is the same when done twice (a start) only."""
    client = parameter_client(node, target, timeout)
    answer = ask(executor, lambda: client.set_parameters([prm]), timeout)
    if answer is None:
        raise ConfigError(f"{target} set {prm.name}: no answer within {timeout:g} s")
    result = answer.result().results[0]
    if not result.successful:
        raise ConfigError(f"{target} refused {prm.name} = {prm.value}: {result.reason}")


def value_text(value: ParameterValue | Any) -> str:
    """A parameter value as the user typed it (YAML flow style)."""
    if isinstance(value, ParameterValue):
        value = parameter_value_to_python(value)
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
