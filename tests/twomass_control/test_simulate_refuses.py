"""``twomass simulate`` refuses design targets with non-finite gains, before writing anything."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import run_cli


@pytest.mark.parametrize(("assignment", "expected"), [
    ("controller.w0=inf", "parameter 'controller.w0' = inf 1/s: expected a finite number"),
    ("controller.xi=inf", "parameter 'controller.xi' = inf: expected a finite number"),
    ("controller.T1=inf", "parameter 'controller.T1' = inf s: expected a finite number"),
    ("controller.T2=1e-310", "parameters 'controller.w0' = 40.0, 'controller.xi' = 0.7, "
                             "'controller.T1' = 0.203, 'controller.T2' = 1e-310"),
    ("controller.w0=1e100", "parameters 'controller.w0' = 1e+100"),
])
def test_refused_in_one_line_and_no_bag(tmp_path: Path, assignment: str, expected: str) -> None:
    """Exit 2, one line on stderr naming the parameters, and no bag directory left."""
    out = tmp_path / "run"
    proc = run_cli("simulate", "--scenario", "step", "--set", assignment, "--out", str(out))
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"twomass: error: {expected}")
    assert proc.stderr.count("\n") == 1 and proc.stdout == ""
    assert list(tmp_path.iterdir()) == []
