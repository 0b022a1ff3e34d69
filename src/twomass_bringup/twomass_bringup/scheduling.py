"""CPU and priority planning for the sample node processes (``--realtime-priority``, ``--cpus``).

The launcher passes the plan to each process in its environment
(``twomass_common.environment``); the node applies it to every thread at its start
(``twomass_nodes.sample_node.realtime_setup``).
"""

from __future__ import annotations

import os
from collections.abc import Callable

from twomass_bringup.graph import NodeLaunch
from twomass_common.environment import ENV_CPUS, ENV_PRIORITY
from twomass_common.errors import ConfigError

__all__ = ["SAMPLE_ROLES", "cpu_plan", "rt_refusal", "sched_env"]

SAMPLE_ROLES = ("plant", "reference", "controller", "estimator")


def cpu_plan(local: list[NodeLaunch], cpus: str | None,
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


def rt_refusal(priority: int) -> str:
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


def sched_env(local: list[NodeLaunch], priority: int, cpus: str | None,
              say: Callable[[str], None]) -> dict[str, dict[str, str]]:
    """Environment that sets each sample node's priority and CPUs at its start."""
    plan = cpu_plan(local, cpus, say)
    if priority:
        why = rt_refusal(priority)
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
