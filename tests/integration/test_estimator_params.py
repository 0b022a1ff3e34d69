"""The estimator node declares a model-based estimator's config fields as ROS parameters."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from tests.conftest import run_cli

BIN = Path(sys.executable).parent


def test_kalman_settings_are_parameters(ros_env: dict[str, str]) -> None:
    """-p r:=... reaches the filter, reads back with param get; a bad value is one line."""
    node = subprocess.Popen([str(BIN / "twomass-estimator"), "--ros-args", "-r", "__node:=est",
                             "-p", "estimator:=kalman", "-p", "r:=1e-6"], env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        got = run_cli("param", "get", "/est", "r", env=ros_env)
        while got.returncode != 0 and time.monotonic() < deadline:
            got = run_cli("param", "get", "/est", "r", env=ros_env)
        assert got.returncode == 0, got.stderr
        assert float(got.stdout.strip()) == 1e-6
        q = run_cli("param", "get", "/est", "q_w2", env=ros_env, check=True)
        assert float(q.stdout.strip()) > 0
    finally:
        node.terminate()
        node.communicate(timeout=20)
    bad = subprocess.run([str(BIN / "twomass-estimator"), "--ros-args", "-p",
                          "estimator:=kalman", "-p", "r:=-1"], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and "kalman.r" in lines[0] and "expected > 0" in lines[0]
