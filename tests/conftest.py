"""Shared fixtures: the installed ``twomass`` CLI; domains come from twomass_testing.

The project's own pytest plug-in (``twomass_testing``, loaded by its entry point)
gives every test its own DDS domain (``ros_domain``), graphs and nodes as real
processes (``launch_graph``, ``start_node``) and the test's own rclpy node
(``ros_client``). ``ros_env`` is the environment those processes get.

``make test`` runs the suite on pytest-xdist workers (``--dist loadfile``): the README's
run first, the modules without graphs beside it, then the slowest graph modules; each
test module stays on one worker, so that a module-scoped
fixture (a bag its tests all read, a colcon build, the README's run) is made once.
(pytest-xdist's ``loadgroup`` cannot do it with this pytest: it renames a test by an
attribute pytest 9 no longer reads, so ``xdist_group`` marks group nothing.)
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from twomass_testing.plugin import next_domain_id  # noqa: F401  (tests import it from here)

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
# The pace of a lockstep graph that runs on while a test works against it
# (--keep-running): its CPU goes by the sample, so at a quarter of real time it leaves
# the cores to the commands the test runs, and its samples still come faster than any
# of them needs.
KEEP_PACE = ("--rate", "0.25")


# The README's examples run first among the graphs (two minutes, one after the other,
# with a real-time graph among them that must keep its period: beside a worker busy
# training networks, a started estimator stalled for 0.25 s and was left).
README_RUN = "tests/test_readme.py"
# Then the slowest modules of graphs (a minute or more on two cores), in this order, so
# that no worker is left with one of them at the end.
SLOW_FIRST = (
    "tests/integration/test_two_hosts.py",
    "tests/integration/test_feedback_swap.py",
    "tests/integration/test_view_operate.py",
    "tests/integration/test_recorder_faults.py",
    "tests/integration/test_graph_tools.py",
    "tests/integration/test_view.py",
    "tests/test_colcon.py",
    "tests/test_docker.py",
)
# Modules that start graphs (or a colcon build).
GRAPHS = (README_RUN, "tests/integration/", "tests/test_colcon.py", "tests/test_docker.py",
          "examples/",
          "tests/twomass_estimators/test_plugin.py", "tests/twomass_cli/test_experiment",
          "tests/twomass_cli/test_outputs.py", "tests/twomass_cli/test_refused_up_front.py",
          "tests/twomass_common/test_loading.py", "tests/twomass_common/test_bad_files.py")


def _rank(item: pytest.Item) -> int:
    """Where ``item`` starts: the modules without graphs first, then the README, then
    SLOW_FIRST in its order, then the other graph modules."""
    node = item.nodeid
    if not node.startswith(GRAPHS):
        return 0
    if node.startswith(README_RUN):
        return 1
    return 2 + next((i for i, p in enumerate(SLOW_FIRST) if node.startswith(p)),
                    len(SLOW_FIRST))


# `make test` runs the suite in three phases (docs/development.md): "parallel", the
# modules without graphs on two workers, one per core (they compute: training,
# simulation); "graphs", the modules that start graphs, on two workers (two graph tests
# at once each took about 10 % longer than alone; three at once overloaded the cores);
# "alone", the real-time modules whose verdict depends on the loop keeping its period,
# one after the other on an otherwise idle machine (beside another graph, the
# stopped-plant run's fed-back Kalman filter once drove the torque to its limit).
# Unset: everything.
PHASE_ENV = "TWOMASS_TEST_PHASE"
PHASES = ("parallel", "graphs", "alone")
ALONE = ("tests/integration/test_missed_samples.py",
         # Real time against a stopped recorder: samples are lost only if the plant kept
         # publishing at 1 kHz meanwhile (beside another graph it skipped enough periods
         # that nothing was lost); the replay's pace is read from the recorder's receive
         # times (beside another graph, 0.39 of the bag's spacing against 0.5).
         "tests/integration/test_recorder_faults.py::test_samples_a_stopped_recorder_missed",
         "tests/integration/test_recorder_faults.py::test_play_then_record_gives_same")


def _phase(node: str) -> str:
    """The phase of the test (or module) with node id ``node``."""
    if node.startswith(ALONE):
        return "alone"
    return "graphs" if node.startswith(GRAPHS) else "parallel"


def _file_phases(rel: str) -> set[str]:
    """The phases that tests of the module at ``rel`` (repository-relative) can be in:
    its own, and that of any ALONE entry naming some of its tests."""
    return {_phase(rel)} | {_phase(e) for e in ALONE if e.startswith(rel + "::")}


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """Under TWOMASS_TEST_PHASE, a module none of whose tests are of that phase is not
    imported at all: collecting the whole suite costs each pytest process (every phase,
    every worker) about 9 s of CPU."""
    phase = os.environ.get(PHASE_ENV, "")
    name = collection_path.name
    if phase not in PHASES or not (name.startswith("test_") and name.endswith(".py")):
        return None
    try:
        rel = collection_path.resolve().relative_to(REPO).as_posix()
    except ValueError:
        return None
    return True if phase not in _file_phases(rel) else None


@pytest.hookimpl(wrapper=True)
def pytest_collection(session: pytest.Session) -> object:
    """Collect with bytecode writing on, for pytest's own cache of the test modules.

    PYTHONDONTWRITEBYTECODE=1 (set on this machine, as in many images) also stops pytest
    from keeping the test modules it rewrote for its assertion messages, so every pytest
    process rewrote all of them again. Only this process's collection writes; the nodes
    and commands the tests start keep the environment as a user has it.
    """
    before = sys.dont_write_bytecode
    sys.dont_write_bytecode = False
    try:
        return (yield)
    finally:
        sys.dont_write_bytecode = before


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """In the order of _rank (pytest-xdist hands out the modules in this order); only
    the phase's tests where TWOMASS_TEST_PHASE names one."""
    items.sort(key=_rank)  # stable: the rest keeps its order
    phase = os.environ.get(PHASE_ENV, "")
    if phase and phase not in PHASES:
        raise pytest.UsageError(f"{PHASE_ENV}={phase!r}: expected one of {', '.join(PHASES)}")
    if phase:
        keep = [i for i in items if _phase(i.nodeid) == phase]
        gone = [i for i in items if _phase(i.nodeid) != phase]
        config.hook.pytest_deselected(items=gone)
        items[:] = keep


@pytest.fixture(autouse=True)
def _own_domain(ros_domain: int) -> int:
    """Every test on a DDS domain of its own, also one that only expects a refusal: a
    ``twomass launch`` refused for its input still looks for another run on its domain
    first, and on the domain of the whole suite it met another worker's."""
    return ros_domain


@pytest.fixture
def ros_env(ros_domain: int) -> dict[str, str]:
    """Environment for node processes: loopback discovery and the test's own domain."""
    return dict(os.environ)


def run_cli(*args: str, env: dict[str, str] | None = None, timeout: float = 300,
            check: bool = False) -> subprocess.CompletedProcess[str]:
    """Run ``twomass ARGS...`` as a user would and capture its output."""
    proc = subprocess.run([str(BIN / "twomass"), *args], capture_output=True, text=True,
                          env=env, timeout=timeout, check=False)
    if check and proc.returncode != 0:
        raise AssertionError(f"twomass {' '.join(args)} failed ({proc.returncode}):\n"
                             f"{proc.stdout}\n{proc.stderr}")
    return proc


def one_line_error(proc: subprocess.CompletedProcess[str], *words: str) -> str:
    """The single stderr line of a refused command (exit code 2) holding ``words``."""
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twomass: error: "), lines
    for w in words:
        assert w in lines[0], lines[0]
    return str(lines[0])


@pytest.fixture
def cli() -> object:
    """The ``run_cli`` helper."""
    return run_cli

