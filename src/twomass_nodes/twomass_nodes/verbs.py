"""What ``twomass estimator list|start|stop|reload`` and ``twomass use`` do, on a given node.

One code path for every front end: the CLI calls these with the short-lived node of its
session, the Foxglove viewer with a node of its own that lives as long as it does. Each
returns the line the CLI prints and raises ConfigError with the reason for a refusal.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from rclpy.executors import Executor
from rclpy.node import Node

from twomass_common.errors import ConfigError

__all__ = ["Starting", "check_model", "check_start", "parse_params", "reload", "start", "stop",
           "use"]

START_TIMEOUT = 20.0  # s to wait for a started estimator's first estimate
USE_TIMEOUT = 20.0  # s to wait for the first command that uses a new source
STOP_WAIT = 10.0  # s for a stopped estimator's process to end


def parse_params(items: Sequence[str]) -> list[tuple[str, str]]:
    """``KEY:=VALUE`` items (``-p`` of ``estimator start``) as (key, value text) pairs."""
    out = []
    for item in items:
        key, sep, value = item.partition(":=")
        if not sep or not key:
            raise ConfigError(f"-p {item!r}: expected KEY:=VALUE")
        out.append((key, value))
    return out


def _end(proc: subprocess.Popen[bytes]) -> None:
    """Stop a started estimator process: SIGTERM, then SIGKILL after 3 s."""
    proc.terminate()
    try:
        proc.wait(3.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def check_start(name: str, model: str | None) -> str | None:
    """Refuse an unknown estimator or a missing model before any ROS work; the model's path."""
    from twomass_estimators import registry

    if name not in registry.available():
        raise ConfigError(f"unknown estimator {name!r} (expected one of: "
                          f"{', '.join(registry.available())})")
    return check_model(model) if model else None


def check_model(model: str) -> str:
    """The absolute path of an existing model file or folder; else a ConfigError."""
    path = Path(model).resolve()
    if not path.exists():
        raise ConfigError(f"model '{model}' not found (expected a model file or folder)")
    return str(path)


class Starting:
    """The process of an estimator being started, spawned before the ROS session that
    finds the run: it imports its code meanwhile (``manage.spawn_estimator``).

    Refuses an unknown estimator, a missing model or a name this machine runs already at
    once, before any ROS work. As a context manager: left before ``start`` handed the
    process its run, the process ends; either way this side's lock is released (the
    process holds its own copy while it lives).
    """

    def __init__(self, name: str, model: str | None) -> None:
        from twomass_nodes import locks, manage

        self.model = check_start(name, model)
        self.lock = locks.estimator_lock(os.environ.get("ROS_DOMAIN_ID", "0"), name)
        self.log = Path(tempfile.gettempdir()) / f"twomass-estimator-{name}-{os.getpid()}.log"
        self.handed = False
        self.t0 = time.monotonic()
        try:
            self.proc = manage.spawn_estimator(name, self.log, self.lock)
        except BaseException:
            self._release()
            raise

    def __enter__(self) -> Starting:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _release(self) -> None:
        if self.lock is not None:
            os.close(self.lock)
            self.lock = None

    def close(self) -> None:
        """End the process unless it was handed its run; release this side's lock."""
        from twomass_nodes import manage

        if not self.handed:
            manage.hand_arguments(self.proc, None)  # at EOF it ends by itself
            try:
                self.proc.wait(3.0)
            except subprocess.TimeoutExpired:
                _end(self.proc)
            self.log.unlink(missing_ok=True)
            self.handed = True
        self._release()


def start(node: Node, ex: Executor, name: str, *, model: str | None = None,
          params: Sequence[tuple[str, str]] = (), timeout: float = START_TIMEOUT,
          starting: Starting | None = None) -> str:
    """Start estimator ``name`` into the running graph; returns once it estimates.

    ``starting``: its process, spawned before the session (then ``model`` is its).
    """
    from twomass_nodes import manage

    own = starting is None
    starting = Starting(name, model) if starting is None else starting
    try:
        info = manage.run_info(node, ex)
        fqn = "/" + manage.node_name_of(name)
        taken = {n for n, _ in node.get_node_names_and_namespaces()}
        if manage.node_name_of(name) in taken and manage.answers(node, ex, fqn):
            raise ConfigError(f"estimator {name} runs already (node {fqn}): "
                              f"'twomass estimator reload {name} --model FILE' "
                              "replaces its model")
        proc, log = starting.proc, starting.log
        manage.hand_arguments(proc, manage.node_arguments(
            name, info, model=starting.model, params=list(params)))
        starting.handed = True
        try:
            stamp = manage.wait_for_estimate(node, ex, name, proc, timeout)
        except BaseException:  # a timeout, Ctrl-C: nothing half-started stays running
            _end(proc)
            raise
        finally:
            manage.restore_priority(proc)
    finally:
        if own:
            starting.close()
    if stamp is None:
        proc.wait()
        tail = " | ".join(ln for ln in log.read_text(errors="replace").splitlines()
                          if ln.strip())[-400:]
        raise ConfigError(f"estimator {name} ended ({proc.returncode}) before its "
                          f"first estimate: {tail}")
    return (f"started {name} (node /{manage.node_name_of(name)}, pid {proc.pid}, "
            f"log {log}): first estimate at t = {stamp:.3f} s, "
            f"{time.monotonic() - starting.t0:.2f} s after start")


def stop(node: Node, ex: Executor, name: str) -> str:
    """Stop estimator ``name``; the controller leaves it first if it is fed back."""
    from twomass_nodes import locks, manage
    from twomass_nodes.paramclient import get_parameters

    lines = []
    fqn = manage.find(node, ex, name)
    ctrl = manage.controller_fqn(node, ex)
    cur = get_parameters(node, ex, ctrl, ["feedback", "feedback_fallback"])
    if cur["feedback"] == name:
        # Make before break: the controller leaves the estimator before it goes.
        fallback = str(cur["feedback_fallback"])
        if fallback == name:
            fallback = "none"
        t = manage.use(node, ex, fallback)
        lines.append(f"feedback {name} -> {fallback} from t = {t:.3f} s")
    state = manage.state_of(node, ex, fqn)
    if state == "active":
        manage.change_state(node, ex, fqn, "deactivate")
    if not manage.change_state(node, ex, fqn, "shutdown"):
        raise ConfigError(f"{fqn} refused to shut down (state {state})")
    # Returns once a started estimator's process has ended, so that a start of the same
    # name right after is not refused as running.
    if not locks.estimator_ended(os.environ.get("ROS_DOMAIN_ID", "0"), name, STOP_WAIT):
        raise ConfigError(f"{fqn} shut down, but its process still runs after "
                          f"{STOP_WAIT:g} s")
    lines.append(f"stopped {name} ({fqn})")
    return "\n".join(lines)


def reload(node: Node, ex: Executor, name: str, model: str) -> str:
    """Replace the model of estimator ``name`` through a lifecycle cycle."""
    from twomass_nodes import manage
    from twomass_nodes.paramclient import get_parameters, set_parameter

    path = Path(check_model(model))
    fqn = manage.find(node, ex, name)
    old = str(get_parameters(node, ex, fqn, ["model"])["model"])
    t0 = time.monotonic()
    set_parameter(node, ex, fqn, "model", str(path))
    if manage.state_of(node, ex, fqn) == "active":
        manage.change_state(node, ex, fqn, "deactivate")
    manage.change_state(node, ex, fqn, "cleanup")
    if not manage.change_state(node, ex, fqn, "configure"):
        why = manage.describe(node, ex, fqn).get("last_error", "configure failed")
        # Put the running model back: a bad file must not cost the estimator.
        set_parameter(node, ex, fqn, "model", old or '""')
        manage.change_state(node, ex, fqn, "configure")
        manage.change_state(node, ex, fqn, "activate")
        raise ConfigError(f"{name}: model '{model}' refused ({why}); the "
                          "previous model runs on")
    manage.change_state(node, ex, fqn, "activate")
    return f"reloaded {name} with {path} ({time.monotonic() - t0:.2f} s)"


def use(node: Node, ex: Executor, name: str, timeout: float = USE_TIMEOUT) -> str:
    """Feed ``name`` back (true, none or a running estimator)."""
    from twomass_nodes import manage

    t = manage.use(node, ex, name, timeout=timeout)
    return f"feedback {name} from t = {t:.3f} s"
