"""Shared fixtures: an isolated DDS domain per test and the installed ``twomass`` CLI."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
_DOMAINS = itertools.count((os.getpid() * 7) % 80 + 1)


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID that no other test of this run uses (1..230)."""
    return (next(_DOMAINS) - 1) % 230 + 1


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, str]]:
    """Environment for node processes: loopback discovery and a domain of this test's own."""
    dom = str(next_domain_id())
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", dom)
    yield dict(os.environ)


def run_cli(*args: str, env: dict[str, str] | None = None, timeout: float = 300,
            check: bool = False) -> subprocess.CompletedProcess[str]:
    """Run ``twomass ARGS...`` as a user would and capture its output."""
    proc = subprocess.run([str(BIN / "twomass"), *args], capture_output=True, text=True,
                          env=env, timeout=timeout, check=False)
    if check and proc.returncode != 0:
        raise AssertionError(f"twomass {' '.join(args)} failed ({proc.returncode}):\n"
                             f"{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture
def cli() -> object:
    """The ``run_cli`` helper."""
    return run_cli
