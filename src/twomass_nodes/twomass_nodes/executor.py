"""Spinning nodes: the events executor, always with a timeout, and a clean end on signals.

``EventsExecutor.spin()`` and ``spin_once()`` without a timeout hang at 100 % CPU and
ignore signals (docs/platform.md), so everything here passes a timeout.
``run_node`` handles SIGINT and SIGTERM itself: the node's loop ends, its last
samples are acknowledged, then rclpy shuts down (a plain rclpy node would get
``ExternalShutdownException`` from ``spin_once`` instead, also handled here).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Protocol

import rclpy
from rclpy.exceptions import NameValidationException
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions

from twomass_common.dds import use_twomass_profiles
from twomass_common.errors import TwomassError
from twomass_nodes.params import refuse_undeclared_overrides

__all__ = ["SpinningNode", "init_or_refuse", "make_executor", "ros_args_error", "run_node",
           "run_nodes", "spin_until", "stderr_replayed_on_success"]

# Longest a spin_once may block: how quickly a loop notices a flag set outside callbacks.
IDLE_TIMEOUT = 0.1  # s
# Longest a node waits on exit for its subscribers to acknowledge its last samples.
FLUSH_TIMEOUT = 5.0  # s


class SpinningNode(Protocol):
    """A node that runs its own loop on an executor and says how it ended."""

    def spin(self, executor: Executor) -> int:
        """Spin until the node's work is done; return the process exit code."""
        ...

    def request_stop(self) -> None:
        """End the loop soon with exit code 0 (called from a signal handler)."""

    def flush(self, timeout: float) -> None:
        """Wait until every subscriber has acknowledged what this node published."""

    def destroy_node(self) -> None:
        """Release the node's entities."""


def make_executor() -> Executor:
    """The fastest executor here: rclpy's events executor."""
    return EventsExecutor()


def spin_until(executor: Executor, done: Callable[[], bool], timeout: float) -> bool:
    """Spin until ``done()`` is true or ``timeout`` s passed; returns ``done()``."""
    end = time.monotonic() + timeout
    while not done():
        left = end - time.monotonic()
        if left <= 0:
            return done()
        executor.spin_once(timeout_sec=min(left, IDLE_TIMEOUT))
    return True


@contextlib.contextmanager
def stderr_replayed_on_success() -> Iterator[None]:
    """Hold back what C code writes to stderr in the block; replay it unless it raises.

    rcl logs "Failed to parse global arguments" itself before rclpy raises; the one
    line of ours that names the bad argument says it better.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        ok = False
        try:
            yield
            ok = True
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if ok:
                held.seek(0)
                text = held.read()
                if text:
                    sys.stderr.buffer.write(text)
                    sys.stderr.flush()


def ros_args_error(exc: BaseException) -> str:
    """One line for rcl's complaint about ``--ros-args`` (its C source locations dropped)."""
    if type(exc).__name__ == "UnknownROSArgsError":
        return (f"unknown ROS arguments {exc} (expected --ros-args with -r FROM:=TO, "
                "-p NAME:=VALUE, --params-file FILE, --log-level LEVEL)")
    text = " ".join(str(exc).split())
    for prefix in ("failed to initialize rcl: ", "Failed to parse ROS arguments: "):
        text = text.removeprefix(prefix)
    text = text.split(". Error:")[0].split(", at /")[0]
    return (f"bad ROS arguments: {text} (expected -r FROM:=TO with valid ROS names, "
            "-p NAME:=VALUE, --params-file FILE)")


def run_node(factory: Callable[[], SpinningNode], *, prog: str,
             args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the node, spin it, shut down; returns the exit code.

    Bad parameters are one line ``PROG: error: ...`` and exit code 2. SIGINT and SIGTERM
    end the node normally (exit code 0) after its subscribers have acknowledged what it
    published: rclpy's own handlers would shut the context down at once, and a reliable
    writer that goes away takes its unacknowledged samples (a recorder's last second)
    with it.
    """
    return run_nodes([factory], lambda nodes, executor: nodes[0].spin(executor),
                     prog=prog, args=args)


def init_or_refuse(argv: Sequence[str] | None, prog: str = "twomass") -> bool:
    """``rclpy.init`` from the command line; False (one line said why) for bad --ros-args."""
    use_twomass_profiles()
    try:
        with stderr_replayed_on_success():
            rclpy.init(args=list(argv) if argv is not None else sys.argv)
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as exc:
        print(f"{prog}: error: {ros_args_error(exc)}", file=sys.stderr, flush=True)
        return False
    return True


def run_nodes(factories: Sequence[Callable[[], SpinningNode]],
              spin: Callable[[Sequence[SpinningNode], Executor], int], *, prog: str,
              args: Sequence[str] | None = None) -> int:
    """``run_node`` for several nodes in one process: one executor, one ``spin`` loop.

    ``spin(nodes, executor)`` runs until the work is done and returns the exit code;
    a signal asks every node to stop, and every node flushes before shutdown.
    """
    nodes: list[SpinningNode] = []

    def on_signal(signum: int, frame: object) -> None:
        if not nodes:
            raise KeyboardInterrupt
        for node in nodes:
            node.request_stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    use_twomass_profiles()
    try:
        try:
            with stderr_replayed_on_success():
                rclpy.init(args=list(args) if args is not None else sys.argv,
                           signal_handler_options=SignalHandlerOptions.NO)
        except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as exc:
            print(f"{prog}: error: {ros_args_error(exc)}", file=sys.stderr, flush=True)
            return 2
        try:
            for factory in factories:
                nodes.append(factory())
            for node in nodes:
                refuse_undeclared_overrides(node)  # type: ignore[arg-type]
        except TwomassError as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
            return 2
        except (_rclpy.RCLError, _rclpy.UnknownROSArgsError, NameValidationException) as exc:
            # Node-local --ros-args (twomass-nodes) are parsed when the node is made.
            print(f"{prog}: error: {ros_args_error(exc)}", file=sys.stderr, flush=True)
            return 2
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)  # type: ignore[arg-type]
        code = spin(nodes, executor)
        end = time.monotonic() + FLUSH_TIMEOUT
        for node in nodes:
            node.flush(max(end - time.monotonic(), 0.0))
        return code
    except (ExternalShutdownException, KeyboardInterrupt):
        return 0
    except Exception as exc:
        # A fault of ours, not of the input: one line, and the traceback on request.
        if os.environ.get("TWOMASS_DEBUG"):
            raise
        print(f"{prog}: internal error: {type(exc).__name__}: {exc} (run again with "
              "TWOMASS_DEBUG=1 for the traceback, and report it)", file=sys.stderr,
              flush=True)
        return 1
    finally:
        for node in nodes:
            with contextlib.suppress(Exception):  # the context may be gone already
                node.destroy_node()
        rclpy.try_shutdown()
