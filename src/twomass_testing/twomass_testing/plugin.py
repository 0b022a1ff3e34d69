"""The pytest fixtures (registered through the ``pytest11`` entry point)."""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from twomass_common.dds import PROFILES_ENV, profiles_file
from twomass_testing.processes import GraphProcess, NodeProcess
from twomass_testing.streams import RosClient

__all__ = ["launch_graph", "next_domain_id", "ros_client", "ros_domain", "start_node"]

_MAX_DOMAIN = 230  # the highest ROS_DOMAIN_ID whose DDS ports fit below 65536


def _domains() -> Iterator[int]:
    """This process's ROS_DOMAIN_IDs, 1..230, starting where the run's pid puts them, so
    that parallel pytest runs on one machine rarely meet.

    Under pytest-xdist worker ``gwI`` of N takes every N-th domain from the start that
    all workers share (their parent's pid), so no two workers ever use the same one.
    """
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if worker.startswith("gw"):
        index, count = int(worker[2:]), int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
        start = os.getppid()
    else:
        index, count, start = 0, 1, os.getpid()
    span = _MAX_DOMAIN - _MAX_DOMAIN % count  # a multiple of count: wrapping keeps I mod N
    for k in itertools.count():
        yield ((start * 7) % 80 + index + k * count) % span + 1


_DOMAINS = _domains()


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID that no other test of this pytest run uses (nor another worker's)."""
    return next(_DOMAINS)


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> int:
    """An isolated DDS domain: loopback only, a domain id of this test's own (in os.environ),
    and the Fast DDS settings the twomass processes use."""
    dom = next_domain_id()
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv(PROFILES_ENV, profiles_file())
    monkeypatch.setenv("ROS_DOMAIN_ID", str(dom))
    return dom


@pytest.fixture
def launch_graph(ros_domain: int, tmp_path: Path) -> Iterator[Callable[..., GraphProcess]]:
    """Start ``twomass launch ARGS`` (real processes); every graph is stopped after the test."""
    started: list[GraphProcess] = []

    def start(*args: str, connected: bool = True, timeout: float = 120.0) -> GraphProcess:
        g = GraphProcess(list(args), dict(os.environ), cwd=tmp_path)
        started.append(g)
        if connected:
            g.wait_connected(timeout)
        return g

    yield start
    for g in started:
        g.stop()


@pytest.fixture
def start_node(ros_domain: int, tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Start a node executable with ``--ros-args ...``; every node is stopped after the test."""
    started: list[NodeProcess] = []

    def start(executable: str, *ros_args: str) -> NodeProcess:
        n = NodeProcess(executable, list(ros_args), dict(os.environ), cwd=tmp_path)
        started.append(n)
        return n

    yield start
    for n in started:
        n.stop()


@pytest.fixture
def ros_client(ros_domain: int) -> Iterator[RosClient]:
    """The test's own rclpy node on the test's domain."""
    client = RosClient(ros_domain)
    try:
        yield client
    finally:
        client.close()
