"""A ROS node in a thread of its own, for the calls of the viewer that wait for an answer.

The viewer's main loop must never block (it forwards the topics), and the Foxglove SDK
calls back on its own threads. A call that waits (a SetParameters, an estimator that is
started and waited for) runs here instead: a thread with its own node and executor, one
job at a time, in order. The node is on the viewer's context: one DDS participant for
the whole process, since every participant more is discovery work for every node of
the run. The same functions the CLI calls with its short-lived session node get this
node (``manage``, ``verbs``, ``paramclient``).
"""

from __future__ import annotations

import contextlib
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

__all__ = ["Busy", "RosWorker"]

T = TypeVar("T")
Job = Callable[[Node, Executor], Any]


class Busy(RuntimeError):
    """The worker has as many jobs waiting as it takes."""


class RosWorker:
    """Runs jobs ``fn(node, executor)`` one after the other on a node of its own."""

    def __init__(self, name: str, context: Context, *, depth: int = 16) -> None:
        """Start the thread; its node (``name``) is made there, on ``context``."""
        self.name, self._context = name, context
        self._jobs: queue.Queue[tuple[Job, Future[Any]] | None] = queue.Queue(maxsize=depth)
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, fn: Callable[[Node, Executor], T]) -> Future[T]:
        """Queue ``fn``; Busy when ``depth`` jobs wait already (a flood is refused, not queued)."""
        fut: Future[T] = Future()
        try:
            self._jobs.put_nowait((fn, fut))
        except queue.Full:
            raise Busy(f"{self._jobs.maxsize} requests wait already; try again") from None
        return fut

    def call(self, fn: Callable[[Node, Executor], T], timeout: float) -> T:
        """Run ``fn`` and wait for its result (its exception is raised here)."""
        return self.submit(fn).result(timeout=timeout)

    def _run(self) -> None:
        context = self._context
        node = rclpy.create_node(self.name, context=context, use_global_arguments=False,
                                 enable_rosout=False, start_parameter_services=False)
        executor = EventsExecutor(context=context)  # executor.make_executor's kind
        executor.add_node(node)
        self._ready.set()
        try:
            while (item := self._jobs.get()) is not None:
                fn, fut = item
                if not fut.set_running_or_notify_cancel():
                    continue
                try:
                    fut.set_result(fn(node, executor))
                except BaseException as exc:  # handed to the caller, never ends the thread
                    fut.set_exception(exc)
        finally:
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()

    def close(self) -> None:
        """End the thread after the job under way (waiting ones are dropped)."""
        while True:
            try:
                item = self._jobs.get_nowait()
            except queue.Empty:
                break
            if item is not None:
                item[1].cancel()
        with contextlib.suppress(queue.Full):
            self._jobs.put(None, timeout=1.0)
        self._thread.join(timeout=5.0)

