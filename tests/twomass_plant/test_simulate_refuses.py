"""``twomass simulate`` refuses plant values the kernel cannot run, before writing anything."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import run_cli


@pytest.mark.parametrize(("assignment", "expected"), [
    ("plant.Ts=inf", "parameter 'plant.Ts' = inf s: expected a finite number"),
    ("plant.Ts=1e-9", "1e-09 s"),
    ("plant.me_noise=inf", "parameter 'plant.me_noise' = inf p.u.: expected a finite number"),
])
def test_refused_in_one_line_and_no_bag(tmp_path: Path, assignment: str, expected: str) -> None:
    """Exit 2, one line on stderr naming the parameter, and no bag directory left."""
    out = tmp_path / "run"
    proc = run_cli("simulate", "--scenario", "step", "--set", assignment, "--out", str(out))
    assert proc.returncode == 2
    assert proc.stderr.startswith("twomass: error: ") and expected in proc.stderr
    if assignment == "plant.Ts=1e-9":  # the step scenario lasts 1 s
        assert "1000000000 samples" in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stdout == ""
    assert list(tmp_path.iterdir()) == []
