"""Every parameter of every node of the run, in Foxglove's Parameters panel.

Names are ``<node>.<parameter>`` with the node's full name: ``/controller.feedback``,
``/plant.command_timeout``. The values are read from each node (ListParameters,
GetParameters) once it appears, and kept current from ``/parameter_events``, which
every rclpy node publishes on each change, whoever made it (``twomass use``, ``twomass
param set``, the controller's own fallback): a subscribed client hears of it at once.
A set from a client goes to the node's own SetParameters service exactly as ``twomass
param set`` sends it (``paramclient.set_parameter``: the text form, converted to the
type of the current value), so the node validates it; a refusal comes back to the
clients as a status naming the node's reason, and the value stays as it was.
"""

from __future__ import annotations

import array
import functools
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any

import foxglove
from rcl_interfaces.msg import ParameterEvent
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python

from twomass_common.errors import ConfigError
from twomass_nodes.operate.access import TOKEN_PARAMETER, Access
from twomass_nodes.operate.worker import Busy, RosWorker
from twomass_nodes.paramclient import get_parameters, list_parameters, set_parameter, value_text

__all__ = ["ParameterBridge", "split_name", "to_foxglove"]

LOAD_TIMEOUT = 2.0  # s for a new node's parameter services to answer
RETRY = 2.0  # s before a node that did not answer is asked again (doubled each time)
RETRY_MAX = 60.0  # s
SET_WAIT = 5.0  # s a client's set waits for the node's answer
Status = Callable[[str, "foxglove.websocket.StatusLevel"], None]


def split_name(name: str) -> tuple[str, str] | None:
    """``/controller.feedback`` as (``/controller``, ``feedback``); None if not of that form."""
    node, dot, param = name.partition(".")
    if not dot or not param or not node.startswith("/") or len(node) < 2:
        return None
    return node, param


def to_foxglove(name: str, value: Any) -> foxglove.Parameter:
    """A ROS parameter's Python value as a Foxglove parameter (arrays as lists)."""
    if isinstance(value, (array.array, tuple)):
        value = list(value)
    if isinstance(value, list) and value and isinstance(value[0], bytes):
        value = b"".join(value)  # a ROS byte array comes as a list of one-byte bytes
    try:
        return foxglove.Parameter(name, value=value)
    except (TypeError, ValueError, OverflowError):
        return foxglove.Parameter(name, value=str(value))  # shown, if not as its type


class ParameterBridge:
    """The run's parameters: a cache for reading, the nodes' services for writing."""

    def __init__(self, worker: RosWorker, access: Access, status: Status,
                 publish: Callable[[list[foxglove.Parameter]], None]) -> None:
        """``publish`` sends values to the subscribed clients; ``status`` a line to all."""
        self._worker, self._access, self._status, self._publish = (worker, access, status,
                                                                   publish)
        self._lock = threading.Lock()
        self._values: dict[str, Any] = {}
        self._nodes: dict[str, set[str]] = {}  # node -> its parameter names
        self._loading: set[str] = set()
        self._retry: dict[str, float] = {}  # node -> when to ask again
        self._waits: dict[str, float] = {}  # node -> how long it waits before that

    # -- reading ------------------------------------------------------------------------

    def follow(self, nodes: Iterable[str]) -> None:
        """The run's nodes now (main thread, each discovery): load new ones, drop gone ones."""
        now = time.monotonic()
        current = set(nodes)
        with self._lock:
            for gone in set(self._nodes) - current:
                for p in self._nodes.pop(gone):
                    self._values.pop(f"{gone}.{p}", None)
            new = [n for n in current - set(self._nodes) - self._loading
                   if self._retry.get(n, 0.0) <= now]
            self._loading.update(new)
        for fqn in new:
            try:
                self._worker.submit(functools.partial(self._load, fqn))
            except Busy:
                with self._lock:
                    self._loading.discard(fqn)

    def _load(self, fqn: str, node: Node, ex: Executor) -> None:
        """Worker: read every parameter of ``fqn`` and hand them to subscribed clients."""
        try:
            names = list_parameters(node, ex, fqn, LOAD_TIMEOUT)
            values = get_parameters(node, ex, fqn, names, LOAD_TIMEOUT) if names else {}
        except Exception:  # gone, silent, or an answer we cannot read: asked again later
            with self._lock:
                self._loading.discard(fqn)
                # Ever later: a node without parameter services must not keep the worker.
                wait = min(self._waits.get(fqn, RETRY / 2) * 2, RETRY_MAX)
                self._waits[fqn] = wait
                self._retry[fqn] = time.monotonic() + wait
            return
        with self._lock:
            self._loading.discard(fqn)
            self._retry.pop(fqn, None)
            self._waits.pop(fqn, None)
            self._nodes[fqn] = set(values)
            for p, v in values.items():
                self._values[f"{fqn}.{p}"] = v
        self._publish([to_foxglove(f"{fqn}.{p}", v) for p, v in values.items()])

    def on_event(self, msg: ParameterEvent) -> None:
        """A node's parameters changed (whoever changed them): cache, then subscribers."""
        changed = []
        with self._lock:
            if msg.node not in self._nodes and msg.node not in self._loading:
                return  # not a node of the run (the viewer's own, a CLI's), or not yet read
            names = self._nodes.setdefault(msg.node, set())
            for p in [*msg.new_parameters, *msg.changed_parameters]:
                key = f"{msg.node}.{p.name}"
                value = parameter_value_to_python(p.value)
                names.add(p.name)
                self._values[key] = value
                changed.append(to_foxglove(key, value))
            for p in msg.deleted_parameters:
                names.discard(p.name)
                self._values.pop(f"{msg.node}.{p.name}", None)
        if changed:
            self._publish(changed)

    def get(self, names: list[str]) -> list[foxglove.Parameter]:
        """The values of ``names`` (all when empty); an unknown name gets a status."""
        with self._lock:
            if not names:
                return [to_foxglove(k, v) for k, v in sorted(self._values.items())]
            known = [to_foxglove(n, self._values[n]) for n in names if n in self._values]
            unknown = [n for n in names if n not in self._values and n != TOKEN_PARAMETER]
        if unknown:
            self._status(f"unknown parameter {unknown[0]} (expected NODE.NAME of a node "
                         "of the run, e.g. /controller.feedback)",
                         foxglove.websocket.StatusLevel.Warning)
        return known

    # -- writing ------------------------------------------------------------------------

    def set(self, client: int, params: list[foxglove.Parameter]) -> list[foxglove.Parameter]:
        """Set each through its node; returns every value as it is afterwards."""
        out: list[foxglove.Parameter] = []
        for p in params:
            if p.name == TOKEN_PARAMETER:
                self._give_token(client, p.get_value())
                out.append(foxglove.Parameter(p.name))  # no value: never sent to anyone
                continue
            value = self._set_one(client, p)
            if value is not None:
                out.append(value)
        return out

    def _give_token(self, client: int, given: object) -> None:
        if not self._access.token:
            self._status("this viewer takes no token", foxglove.websocket.StatusLevel.Warning)
        elif self._access.unlock(client, given):
            self._status("token accepted: this client may control the rig",
                         foxglove.websocket.StatusLevel.Info)
        else:
            self._status("wrong token", foxglove.websocket.StatusLevel.Error)

    def _current(self, name: str) -> foxglove.Parameter | None:
        with self._lock:
            return to_foxglove(name, self._values[name]) if name in self._values else None

    def _set_one(self, client: int, p: foxglove.Parameter) -> foxglove.Parameter | None:
        error = foxglove.websocket.StatusLevel.Error
        where = split_name(p.name)
        current = self._current(p.name)
        why = self._access.refusal(client, f"set {p.name}")
        if why:
            self._status(why, error)
            return current
        if where is None or current is None:
            self._status(f"set {p.name} refused: unknown parameter (expected NODE.NAME of a "
                         "node of the run, e.g. /controller.feedback)", error)
            return None
        value = p.get_value()
        if value is None or isinstance(value, dict):
            self._status(f"set {p.name} refused: {value!r} is not a parameter value "
                         "(expected a number, bool, string or list)", error)
            return current
        fqn, name = where
        text = value_text(value)
        try:
            fut = self._worker.submit(
                lambda node, ex: set_parameter(node, ex, fqn, name, text, LOAD_TIMEOUT))
            new = fut.result(timeout=SET_WAIT)
        except Busy as exc:
            self._status(f"set {p.name} refused: {exc}", error)
            return current
        except FutureTimeout:
            self._status(f"set {p.name}: {fqn} has not answered within {SET_WAIT:g} s",
                         foxglove.websocket.StatusLevel.Warning)
            return current
        except ConfigError as exc:
            self._status(str(exc), error)  # the node's reason; its value is unchanged
            return self._current(p.name)
        with self._lock:
            self._values[p.name] = new
        return to_foxglove(p.name, new)
