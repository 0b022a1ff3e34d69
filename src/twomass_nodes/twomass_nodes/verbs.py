"""What ``twomass estimator list|start|stop|reload`` and ``twomass use`` do, on a given node.

One code path for every front end: the CLI calls these with the short-lived node of its
session, the Foxglove viewer with a node of its own that lives as long as it does. Each
returns the line the CLI prints and raises ConfigError with the reason for a refusal.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path

from rclpy.executors import Executor
from rclpy.node import Node

from twomass_common.errors import ConfigError
from twomass_nodes.prestart import (
    Starting,
    check_model,
    end_process,
    hand_arguments,
    node_arguments,
    restore_priority,
)

__all__ = ["reload", "start", "stop", "use"]

START_TIMEOUT = 20.0  # s to wait for a started estimator's first estimate
USE_TIMEOUT = 20.0  # s to wait for the first command that uses a new source
STOP_WAIT = 10.0  # s for a stopped estimator's process to end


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
        hand_arguments(proc, node_arguments(
            name, info, model=starting.model, params=list(params)))
        starting.handed = True
        try:
            stamp = manage.wait_for_estimate(node, ex, name, proc, timeout)
        except BaseException:  # a timeout, Ctrl-C: nothing half-started stays running
            end_process(proc)
            raise
        finally:
            restore_priority(proc)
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
