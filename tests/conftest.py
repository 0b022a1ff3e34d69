"""Shared fixtures: the installed ``twomass`` CLI; domains come from twomass_testing.

The project's own pytest plug-in (``twomass_testing``, loaded by its entry point)
gives every test its own DDS domain (``ros_domain``), graphs and nodes as real
processes (``launch_graph``, ``start_node``) and the test's own rclpy node
(``ros_client``). ``ros_env`` is the environment those processes get.

``make test`` runs the suite on pytest-xdist workers (``--dist loadfile``): the slowest
tests start first, and each test module stays on one worker, so that a module-scoped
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


# The slowest tests (minutes on two cores), started first so that no worker is left
# with one of them at the end; in this order.
SLOW_FIRST = (
    "tests/test_readme.py::test_readme_examples_run",
    "tests/integration/test_two_hosts.py",
    "tests/integration/test_view.py",
    "tests/integration/test_view_operate.py",
    "tests/test_colcon.py",
    "tests/integration/test_feedback_swap.py",
    "tests/test_docker.py::test_compose_commands_run_the_demo",
)


def _rank(item: pytest.Item) -> int:
    """Where ``item`` starts: its place in SLOW_FIRST, or after all of them."""
    return next((i for i, p in enumerate(SLOW_FIRST) if item.nodeid.startswith(p)),
                len(SLOW_FIRST))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Slowest first (pytest-xdist hands out the modules in this order)."""
    items.sort(key=_rank)  # stable: the rest keeps its order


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

