"""Shared fixtures: the installed ``twomass`` CLI; domains come from twomass_testing.

The project's own pytest plug-in (``twomass_testing``, loaded by its entry point)
gives every test its own DDS domain (``ros_domain``), graphs and nodes as real
processes (``launch_graph``, ``start_node``) and the test's own rclpy node
(``ros_client``). ``ros_env`` is the environment those processes get.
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


@pytest.fixture
def cli() -> object:
    """The ``run_cli`` helper."""
    return run_cli
