"""The task engine: in process with no Dask, on a local cluster, its faults and its end."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.twomass_sim import tasks
from twomass_common.errors import ConfigError
from twomass_sim.cluster import SCHEDULER_ENV, After, Engine, Task, TaskError, TaskFailed

REPO = Path(__file__).resolve().parents[2]


def test_one_worker_runs_in_process_without_dask() -> None:
    """workers=1: the results in order, in this process, and distributed never imported."""
    code = ("import sys; from twomass_sim.cluster import Engine, Task; "
            "from tests.twomass_sim.tasks import square; "
            "print(Engine().run([Task(str(i), square, (i,)) for i in range(4)], 'x')); "
            "print('distributed' in sys.modules, 'dask' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO, check=True).stdout.split("\n")
    assert out[:2] == ["[0, 1, 4, 9]", "False False"]


def test_options_are_checked() -> None:
    """workers < 1, an empty address and both options at once: one line each."""
    for kw, word in (({"workers": 0}, "--workers 0"), ({"scheduler": " "}, "--scheduler"),
                     ({"workers": 2, "scheduler": "tcp://x:1"}, "give one")):
        with pytest.raises(ConfigError, match=word):
            Engine(**kw)  # type: ignore[arg-type]


def test_scheduler_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """$DASK_SCHEDULER_ADDRESS stands in for --scheduler, but not beside --workers."""
    monkeypatch.setenv(SCHEDULER_ENV, "tcp://10.0.0.5:8786")
    assert Engine.from_options(None, None).scheduler == "tcp://10.0.0.5:8786"
    assert Engine.from_options(2, None).scheduler is None
    monkeypatch.delenv(SCHEDULER_ENV)
    assert Engine.from_options(None, None).in_process


def test_in_process_failure_names_the_task() -> None:
    """A bad input stops the run at the task, TaskFailed naming it; later tasks never run."""
    seen: list[int] = []
    with pytest.raises(TaskFailed, match=r"^task plant 1: x = -1: expected >= 0$"):
        Engine().run([Task(f"plant {i}", tasks.bad_input, (x,)) for i, x in
                      enumerate((0, -1, 2))], "t", on_result=lambda i, r: seen.append(i))
    assert seen == [0]
    with pytest.raises(TaskError, match="task b: ZeroDivisionError"):
        Engine().run([Task("b", tasks.broken, (1,))], "t")


def test_after_hands_a_result_on_in_process() -> None:
    """After(j) is task j's result; a reference to a later task is refused up front."""
    got = Engine().run([Task("a", tasks.plus, (3, 0)), Task("b", tasks.plus, (After(0), 1))],
                       "after")
    assert [g[0] for g in got] == [3, 4]
    with pytest.raises(ValueError, match="task a: After"):
        Engine().run([Task("a", tasks.plus, (After(1), 0)), Task("b", tasks.plus, (1, 1))],
                     "x")


def _alive(pids: set[int]) -> set[int]:
    out = set()
    for p in pids:
        try:
            os.kill(p, 0)
        except ProcessLookupError:
            continue
        out.add(p)
    return out


@pytest.mark.timeout(300)
def test_local_cluster_results_failure_and_interrupt(tmp_path: Path) -> None:
    """Two local workers: results in order from both; a bad input fails at once; an
    interrupt cancels the tasks and leaves no worker process behind."""
    with Engine(workers=2) as eng:
        eng.start()  # in the background; run waits for it
        got = eng.run([Task(f"t{i}", tasks.square, (i,)) for i in range(8)], "sq")
        assert got == [i * i for i in range(8)]
        pids = set(eng.run([Task(f"p{i}", tasks.pid, (i,)) for i in range(6)], "pid"))
        assert len(pids) == 2 and os.getpid() not in pids
        # A task after another starts once that one is done, while a slow one still runs.
        (slow, t_slow), (quick, _), (after, t_after) = eng.run(
            [Task("slow", tasks.sleep_then, (2.0, 1)), Task("quick", tasks.sleep_then, (0.1, 2)),
             Task("after quick", tasks.plus, (After(1), 10))], "after")
        assert (slow, quick, after) == (1, 2, 12) and t_after < t_slow
        # glibc's dynamic mmap threshold stays on in the workers (docs/scale-out.md).
        assert eng.run([Task("env", tasks.environ, ("MALLOC_TRIM_THRESHOLD_",))], "env") \
            == [None]
        with pytest.raises(TaskFailed, match=r"^task plant 3: x = -1"):
            eng.run([Task(f"plant {i}", tasks.bad_input, (-1 if i == 3 else i, str(tmp_path)))
                     for i in range(40)], "bad")
        # The failure ends the run at once: the tasks after it are cancelled, not run.
        time.sleep(1.0)  # what was running when it failed may finish
        assert len(list(tmp_path.iterdir())) < 20

        def interrupt(i: int, r: object) -> None:
            raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            eng.run([Task(f"i{i}", tasks.bad_input, (i,)) for i in range(20)], "int",
                    on_result=interrupt)
    deadline = time.monotonic() + 30
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(pids)
