"""Node processes forked from a server that has imported their code already.

A node process spends most of its start-up importing: rclpy, numpy, the cores, and for
a Kalman filter filterpy and scipy, about 0.5 s of CPU each, and a launch starts five
or six of them at once on a machine of two cores. multiprocessing's fork server imports
that code once, while the launcher still plans its run, and forks every node from it.
Each node is still a process of its own, in its own session, with its own log, its own
environment and its own DDS participant (made after the fork); its exit status is
reported as a subprocess's is, and ``ps`` shows its command line. A program that is not
one of the project's node scripts (a graph file may name any executable) starts with
exec, as before.

The server holds no DDS participant and runs no Python thread when it forks; the only
threads it has are the two that the tracing library bundled with the ROS wheels starts
when it is loaded, and they do not exist in the children (which never trace).
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import subprocess
import sys
from collections.abc import Iterable, Sequence
from functools import cache
from importlib.metadata import entry_points
from multiprocessing import resource_tracker
from pathlib import Path
from typing import Any

import setproctitle

__all__ = ["ENV_EXEC", "Forked", "die_with_parent", "forkable", "start", "warm"]

ENV_EXEC = "TWOMASS_EXEC_NODES"  # "1": every node by exec, as a shell would start it
_DIST_PREFIX = "twomass-"  # the project's node scripts (console scripts of twomass_nodes)
_NODE_PACKAGE = "twomass_nodes"
# What every node imports: rclpy and its messages, numpy, the node base classes.
_COMMON = ("rclpy", "rclpy.executors", "rclpy.lifecycle", "numpy", "sensor_msgs.msg",
           "std_msgs.msg", "twomass_nodes.executor", "twomass_nodes.sample_node",
           "setproctitle", __name__)


@cache
def _scripts() -> dict[str, str]:
    """The node scripts of twomass_nodes: name -> ``module:function``."""
    return {ep.name: ep.value for ep in entry_points(group="console_scripts")
            if ep.name.startswith(_DIST_PREFIX) and ep.value.startswith(_NODE_PACKAGE + ".")}


def forkable(argv: Sequence[str]) -> str | None:
    """The ``module:function`` that runs ``argv`` in a forked process, or None for exec.

    Only the project's own node scripts, found where this interpreter installed them:
    a script of the same name elsewhere on disk is someone else's program.
    """
    if os.environ.get(ENV_EXEC) == "1" or not argv:
        return None
    exe = Path(argv[0])
    if exe.parent != Path(sys.executable).parent:
        return None
    return _scripts().get(exe.name)


def warm(executables: Iterable[str], extra: Iterable[str] = ()) -> bool:
    """Start the fork server now, importing what the node scripts ``executables`` and
    the modules ``extra`` need, while the caller does its own work; False if none of
    them is forked.

    The server starts once per launcher; its imports then run beside the caller's.
    """
    if os.environ.get(ENV_EXEC) == "1":
        return False
    scripts = _scripts()
    targets = [scripts[Path(e).name] for e in executables if Path(e).name in scripts]
    if not targets:
        return False
    modules = [*_COMMON, *(t.split(":")[0] for t in targets), *extra]
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(sorted(set(modules), key=modules.index))
    multiprocessing.forkserver.ensure_running()
    return True


class Forked:
    """A forked node process, with the part of ``subprocess.Popen`` the launcher uses."""

    def __init__(self, process: Any, argv: Sequence[str]):
        self._process = process
        self.args = list(argv)
        self.pid: int = process.pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        """Its exit code (negative: the signal that ended it), or None while it runs."""
        if self.returncode is None:
            self.returncode = self._process.exitcode
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait for it to exit; ``subprocess.TimeoutExpired`` if it has not in ``timeout``."""
        self._process.join(timeout)
        code = self.poll()
        if code is None:
            raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
        return code

    def send_signal(self, sig: int) -> None:
        """Send ``sig`` unless it has exited."""
        if self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, sig)

    def kill(self) -> None:
        """SIGKILL."""
        self.send_signal(signal.SIGKILL)


def start(target: str, argv: Sequence[str], log: Path, env: dict[str, str]) -> Forked:
    """Fork the node ``target`` (``module:function``) with ``argv`` as its command line,
    its output in ``log`` and ``env`` as its whole environment."""
    ctx = multiprocessing.get_context("forkserver")
    process = ctx.Process(target=_child, args=(target, list(argv), str(log), dict(env)),
                          name=Path(argv[0]).name, daemon=False)
    process.start()
    return Forked(process, argv)


def die_with_parent() -> None:
    """In a child: get SIGTERM when its parent goes away, however it ends (Linux)."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _leave_the_server() -> None:
    """Close the fork server's "alive" pipe and the resource tracker's pipe in a node.

    multiprocessing hands both to every process it forks (its children may fork in
    turn), and the server lives while any of them is open. A node holding them would
    keep its parent, the server, alive after the launcher was killed, so the node's
    parent-death signal would never come. multiprocessing has no public way to say a
    child is no client; these are the attributes its ``forkserver._serve_one`` sets.
    """
    for holder, attr in ((multiprocessing.forkserver._forkserver, "_forkserver_alive_fd"),
                         (resource_tracker._resource_tracker, "_fd")):
        fd = getattr(holder, attr, None)
        if isinstance(fd, int):
            with contextlib.suppress(OSError):
                os.close(fd)
            setattr(holder, attr, None)


def _child(target: str, argv: list[str], log: str, env: dict[str, str]) -> None:
    """In the forked process: what exec and the launcher's Popen would have set up."""
    _leave_the_server()
    os.setsid()
    # ps, top and pkill -f see the node's own command line, not the server's; its
    # name (PR_SET_NAME, after setproctitle's) is its script's.
    setproctitle.setproctitle(" ".join(argv))
    # SIGTERM when the fork server (which ends with the launcher) goes away.
    die_with_parent()
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6").prctl(15, Path(argv[0]).name.encode()[:15])  # PR_SET_NAME
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    os.environ.clear()
    os.environ.update(env)
    sys.argv = argv
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    module, function = target.split(":")
    # As the console script does: the function's return value is the exit code.
    sys.exit(getattr(importlib.import_module(module), function)())
