"""An estimator's process started ahead of its run (``twomass estimator start``).

The process imports its code (filterpy and scipy for a Kalman filter: most of its
start-up) while the command still looks for the run, and reads its node's arguments
from stdin once the command knows them. This module imports no rclpy, so the command
spawns the process before it imports its own ROS code.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twomass_common.errors import ConfigError

__all__ = ["PREWARM", "Starting", "check_model", "check_start", "end_process",
           "hand_arguments", "node_arguments", "node_name_of", "parse_params",
           "restore_priority", "spawn_estimator"]

STARTUP_NICE = 10  # niceness of a started node until its first estimate
# The estimator process started ahead of its arguments (``spawn_estimator``).
PREWARM = "--prewarm"


def node_name_of(name: str) -> str:
    """Node name of estimator ``name`` in a graph (the graph files' estimator_{estimator})."""
    return f"estimator_{name}"


def spawn_estimator(name: str, log: Path, lock: int | None = None) -> subprocess.Popen[bytes]:
    """Start the process of estimator ``name`` ahead of its arguments, detached.

    It imports the estimator's code (filterpy and scipy for a Kalman filter: most of its
    start-up) while the caller still looks for the run; ``hand_arguments`` then gives it
    the node's arguments, and closing its stdin without them ends it quietly. ``lock``
    (``locks.estimator_lock``) goes to the process, which holds it while it lives.
    """
    argv = [str(Path(sys.executable).parent / "twomass-estimator"), PREWARM, name]
    fh = open(log, "wb")  # noqa: SIM115  (the child keeps it)
    try:
        # Its imports and set-up would take CPU from the running loop: they run at a low
        # priority, and the caller restores it once the node is up (restore_priority).
        return subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT,
                                stdin=subprocess.PIPE, start_new_session=True,
                                pass_fds=() if lock is None else (lock,),
                                preexec_fn=lambda: os.nice(STARTUP_NICE))
    finally:
        fh.close()


def node_arguments(name: str, info: dict[str, Any], *, model: str | None,
                   params: list[tuple[str, str]]) -> list[str]:
    """The ROS arguments of estimator ``name``'s node in the run described by ``info``."""
    mode = str(info.get("mode", "lockstep"))
    plant = info.get("plant") or {}
    values: list[tuple[str, str]] = [
        ("estimator", name), ("preset", str(info.get("preset", "rig"))),
        ("mode", mode), ("use_sim_time", "true" if mode == "lockstep" else "false"),
        ("follow_run", "true"), ("Ts", repr(float(plant.get("Ts", 0.001))))]
    if model:
        values.append(("model", model))
    values += params
    argv = ["--ros-args", "-r", f"__node:={node_name_of(name)}"]
    for key, value in values:
        argv += ["-p", f"{key}:={value}"]
    return argv


def hand_arguments(proc: subprocess.Popen[bytes], argv: list[str] | None) -> None:
    """Give a spawned estimator process its node's arguments (None: end it instead)."""
    assert proc.stdin is not None
    try:
        if argv is not None:
            proc.stdin.write((json.dumps(argv) + "\n").encode())
        proc.stdin.close()
    except BrokenPipeError:
        pass  # it ended already: the caller sees it end and reads why from its log


def restore_priority(proc: subprocess.Popen[bytes]) -> None:
    """Give a started node its normal priority back (where the system allows it)."""
    try:
        os.setpriority(os.PRIO_PROCESS, proc.pid, 0)
        for tid in os.listdir(f"/proc/{proc.pid}/task"):
            os.setpriority(os.PRIO_PROCESS, int(tid), 0)
    except OSError:
        pass  # not permitted (not root): it keeps running at the lower priority


def end_process(proc: subprocess.Popen[bytes]) -> None:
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
    finds the run: it imports its code meanwhile (``spawn_estimator``).

    Refuses an unknown estimator, a missing model or a name this machine runs already at
    once, before any ROS work. As a context manager: left before ``start`` handed the
    process its run, the process ends; either way this side's lock is released (the
    process holds its own copy while it lives).
    """

    def __init__(self, name: str, model: str | None) -> None:
        from twomass_nodes import locks

        self.model = check_start(name, model)
        self.lock = locks.estimator_lock(os.environ.get("ROS_DOMAIN_ID", "0"), name)
        self.log = Path(tempfile.gettempdir()) / f"twomass-estimator-{name}-{os.getpid()}.log"
        self.handed = False
        self.t0 = time.monotonic()
        try:
            self.proc = spawn_estimator(name, self.log, self.lock)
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
        if not self.handed:
            hand_arguments(self.proc, None)  # at EOF it ends by itself
            try:
                self.proc.wait(3.0)
            except subprocess.TimeoutExpired:
                end_process(self.proc)
            self.log.unlink(missing_ok=True)
            self.handed = True
        self._release()


def parse_params(items: Sequence[str]) -> list[tuple[str, str]]:
    """``KEY:=VALUE`` items (``-p`` of ``estimator start``) as (key, value text) pairs."""
    out = []
    for item in items:
        key, sep, value = item.partition(":=")
        if not sep or not key:
            raise ConfigError(f"-p {item!r}: expected KEY:=VALUE")
        out.append((key, value))
    return out
