"""Where a batch of independent tasks runs: in this process, or on a Dask cluster.

``Engine(workers=1)`` runs every task here, one after the other, and imports no Dask
(the behaviour of every command before clusters). ``Engine(workers=N)`` starts a
``distributed.LocalCluster`` of N single-threaded worker processes; ``Engine(scheduler=
ADDRESS)`` connects to a running scheduler (``dask scheduler``, dask-jobqueue). A task is
a module-level function and its arguments, so that any worker that has the packages
installed can run it; it carries everything that decides its result (its own seed), so
the results do not depend on where or in which order the tasks ran. They come back in
the order of the tasks.

Faults: a task that raises fails the run at once (the others are cancelled), naming the
task. A worker that dies has its tasks rerun elsewhere by the scheduler (up to its
``distributed.scheduler.allowed-failures``, 3 by default, deaths per task). Ctrl-C
cancels the submitted tasks and closes a local cluster with all its workers.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from twomass_common.errors import ConfigError, TwomassError

__all__ = ["SCHEDULER_ENV", "After", "Engine", "Task", "TaskError", "TaskFailed"]

SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"
# A local worker's settings: no statistical profiler and no GIL monitor. Both are threads
# that take the GIL every few milliseconds; on a loaded machine every such handover waits
# for the OS to run the other thread, and the task's own thread slows down. And glibc's
# own malloc tuning: Dask's nanny sets MALLOC_TRIM_THRESHOLD_ in every worker, and a fixed
# trim threshold switches off glibc's dynamic mmap threshold, so each large temporary
# array of numpy or torch is a fresh mmap and its page faults: training a network took
# 2.3x as long in a worker as in this process. (A cluster's workers: the same settings in
# their Dask configuration, docs/scale-out.md.)
QUIET_WORKER = {"distributed.worker.profile.enabled": False,
                "distributed.admin.system-monitor.gil.enabled": False,
                "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


@dataclass(frozen=True)
class After:
    """In a task's arguments: the result of the earlier task ``index`` of the same run.

    The task then starts as soon as that one is done, on any worker, without waiting
    for the rest of the run (a network pruned from a trained one).
    """

    index: int


@dataclass(frozen=True)
class Task:
    """One unit of work: its name (shown in progress and errors), function and arguments."""

    name: str
    fn: Callable[..., Any]
    args: tuple[Any, ...] = field(default=())


class TaskFailed(TwomassError):
    """A task failed on its input (a bad parameter): the run stops, naming the task."""


class TaskError(RuntimeError):
    """A task failed for a reason other than its input (a fault of ours, or of a worker)."""


def _failure(task: Task, exc: BaseException) -> Exception:
    """The run's error for ``task`` having raised ``exc``: one line naming the task."""
    if isinstance(exc, TwomassError):
        return TaskFailed(f"task {task.name}: {exc}")
    return TaskError(f"task {task.name}: {type(exc).__name__}: {exc}")


class Engine:
    """Runs tasks in process (``workers=1``), on a local cluster or on a given scheduler."""

    def __init__(self, workers: int = 1, scheduler: str | None = None,
                 preload: Sequence[str] = ()) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"--workers {workers}: expected a whole number >= 1")
        if scheduler is not None and not scheduler.strip():
            raise ConfigError("--scheduler '': expected an address such as "
                              "tcp://10.0.0.5:8786")
        if scheduler is not None and workers != 1:
            raise ConfigError(f"--workers {workers} with --scheduler {scheduler}: give one "
                              "(expected --workers N for a local cluster, or --scheduler "
                              "ADDRESS for a running one)")
        self.workers = workers
        self.scheduler = scheduler
        # Modules a local worker imports as it starts: started early (``start``), the
        # workers import torch and the task code while the caller still imports its own,
        # not after the first task arrived (train-all's first task started 4.2 s in on
        # two workers with it, 5.5 s without).
        self.preload = tuple(preload)
        self._client: Any = None
        self._cluster: Any = None
        self._starting: threading.Thread | None = None
        self._start_error: Exception | None = None
        # (task name, seconds) of every task run in process, for benchmarks' task sizes.
        self.times: list[tuple[str, float]] = []

    @classmethod
    def from_options(cls, workers: int | None, scheduler: str | None,
                     preload: Sequence[str] = ()) -> Engine:
        """The engine of ``--workers``/``--scheduler``; ``$DASK_SCHEDULER_ADDRESS`` stands in
        for ``--scheduler`` when neither is given."""
        if scheduler is None and workers is None:
            scheduler = os.environ.get(SCHEDULER_ENV) or None
        return cls(1 if workers is None else workers, scheduler, preload)

    @property
    def in_process(self) -> bool:
        """Whether the tasks run in this process (no Dask at all)."""
        return self.workers == 1 and self.scheduler is None

    def describe(self) -> str:
        """Where the tasks run, for a command's summary line."""
        if self.in_process:
            return "in process"
        if self.scheduler:
            return f"on the Dask scheduler {self.scheduler}"
        return f"on {self.workers} local Dask workers"

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def start(self) -> None:
        """Start the cluster (or connect to the scheduler) in the background, so that its
        workers come up while this process prepares the tasks; ``run`` waits for it."""
        if self.in_process or self._client is not None or self._starting is not None:
            return

        def connect() -> None:
            try:
                self._open()
            except Exception as exc:  # raised in the caller by _connect
                self._start_error = exc

        self._starting = threading.Thread(target=connect, name="dask-start", daemon=True)
        self._starting.start()

    def _connect(self) -> Any:
        """The Dask client, starting the local cluster on first use."""
        if self._starting is not None:
            self._starting.join()
            self._starting = None
            if self._start_error is not None:
                exc, self._start_error = self._start_error, None
                raise exc
        if self._client is None:
            self._open()
        return self._client

    def _open(self) -> None:
        """Connect to the scheduler, or start the local cluster and connect to it."""
        import dask
        from distributed import Client, LocalCluster

        if self.scheduler:
            try:
                self._client = Client(self.scheduler, timeout="30s")
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"--scheduler {self.scheduler}: cannot connect ({exc}) "
                                  "(expected the address of a running dask scheduler)"
                                  ) from None
        else:
            # One thread per process: the tasks are CPU bound and hold the GIL; no
            # dashboard (it needs bokeh, and a port); the workers' logs only for what
            # is fatal (closing the cluster makes heartbeats fail, which is no news).
            with dask.config.set(QUIET_WORKER):
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                             processes=True, dashboard_address=None,
                                             silence_logs=logging.CRITICAL,
                                             preload=list(self.preload))
            self._client = Client(self._cluster)

    def close(self) -> None:
        """Disconnect, and stop a local cluster with every worker it started."""
        if self._starting is not None:
            self._starting.join()
            self._starting = None
        client, cluster = self._client, self._cluster
        self._client = self._cluster = None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    def run(self, tasks: Sequence[Task], desc: str,
            on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
        """Every task's result, in the order of ``tasks``; ``on_result(i, result)`` as each
        one arrives. The first task to raise stops the run (TaskFailed for bad input).
        An ``After(j)`` among a task's arguments is task j's result (j before it)."""
        from tqdm import tqdm

        for i, t in enumerate(tasks):
            for a in t.args:
                if isinstance(a, After) and not 0 <= a.index < i:
                    raise ValueError(f"task {t.name}: After({a.index}) is not an earlier "
                                     "task of the run")

        bar = tqdm(total=len(tasks), desc=desc, unit="task", file=sys.stderr, leave=False,
                   disable=None)
        try:
            if self.in_process:
                return self._run_here(tasks, bar, on_result)
            return self._run_dask(tasks, bar, on_result)
        finally:
            bar.close()

    def _run_here(self, tasks: Sequence[Task], bar: Any,
                  on_result: Callable[[int, Any], None] | None) -> list[Any]:
        out: list[Any] = []
        for i, t in enumerate(tasks):
            try:
                t0 = time.perf_counter()
                res = t.fn(*(out[a.index] if isinstance(a, After) else a for a in t.args))
                self.times.append((t.name, time.perf_counter() - t0))
            except (KeyboardInterrupt, SystemExit):
                raise
            except Exception as exc:
                bar.set_postfix_str(f"failed: {t.name}")
                raise _failure(t, exc) from exc
            out.append(res)
            bar.update(1)
            if on_result:
                on_result(i, res)
        return out

    def _run_dask(self, tasks: Sequence[Task], bar: Any,
                  on_result: Callable[[int, Any], None] | None) -> list[Any]:
        from distributed import as_completed

        client = self._connect()
        run_id = uuid.uuid4().hex[:8]
        # Unique keys: several runs may share one scheduler; pure=False so that two equal
        # tasks are still two tasks.
        # Priorities in the tasks' order: the scheduler would otherwise pick among tasks
        # submitted together by other criteria, and a failing one could run last.
        futures: list[Any] = []
        for i, t in enumerate(tasks):
            args = (futures[a.index] if isinstance(a, After) else a for a in t.args)
            futures.append(client.submit(t.fn, *args, key=f"{t.name}-{run_id}-{i}",
                                         pure=False, priority=len(tasks) - i))
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[Any] = [None] * len(tasks)
        try:
            # with_results: the results are fetched by the client's event loop as the
            # tasks finish, not one round trip at a time from here.
            for fut, res in as_completed(futures, with_results=True, raise_errors=False):
                i = index[fut.key]
                if fut.status != "finished":
                    exc = fut.exception()
                    bar.set_postfix_str(f"failed: {tasks[i].name}")
                    client.cancel(futures, force=True)
                    raise _failure(tasks[i], exc)
                results[i] = res
                fut.release()
                bar.update(1)
                if on_result:
                    on_result(i, results[i])
        except BaseException:
            # Ctrl-C or a failed task: nothing of this run keeps a worker busy.
            client.cancel(futures, force=True)
            raise
        return results
