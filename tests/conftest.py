"""Shared fixtures: the installed ``twomass`` CLI; domains come from twomass_testing.

The project's own pytest plug-in (``twomass_testing``, loaded by its entry point)
gives every test its own DDS domain (``ros_domain``), graphs and nodes as real
processes (``launch_graph``, ``start_node``) and the test's own rclpy node
(``ros_client``). ``ros_env`` is the environment those processes get.

``make test`` runs the suite on pytest-xdist workers (``--dist loadgroup``): the slowest
tests start first, and the tests of a module with a module-scoped fixture (a bag that
they all read, a colcon build) stay on one worker, so that the fixture is made once.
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
    "tests/twomass_cli/test_report.py",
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


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist reads the xdist_group marks
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Slowest first; a module's tests that share a module-scoped fixture in one group."""
    items.sort(key=_rank)  # stable: the rest keeps its order
    for item in items:
        # pytest has no public accessor for an item's fixture definitions.
        info = getattr(item, "_fixtureinfo", None)
        defs = info.name2fixturedefs.values() if info is not None else ()
        if "readme_folder" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("readme"))  # one README run per worker
        elif any(d[-1].scope in ("module", "class") for d in defs):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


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


@pytest.fixture(scope="session")
def readme_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder the README's examples ran in, in order, as a user runs them: once, for
    the README's test and for those that check what an example made (the report)."""
    from tests.test_readme import run_readme

    folder = tmp_path_factory.mktemp("readme")
    run_readme(folder)
    return folder

