"""``twomass experiment montecarlo`` and ``--workers``: files, shape, refusals, and the same
bytes in metrics.json on one process and on two Dask workers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import run_cli

VARY = "plant.T2=0.5:2,plant.Tc=log:0.8:1.25,plant.eps=0:0.04"
MC = ("experiment", "montecarlo", "--plants", "2", "--seed", "5", "--vary", VARY,
      "--estimators", "kalman,nn_ff", "--closed-loop", "--duration", "0.3")
KEYS = ["eq12_w2", "eq12_ms", "itae", "torsion_rms", "stable"]


@pytest.mark.timeout(600)
def test_montecarlo_same_bytes_on_one_process_and_two_workers(tmp_path: Path) -> None:
    """2 plants, two estimators, closed loop: the issue's JSON shape, plots, table; and
    ``--workers 2`` writes the same metrics.json to the byte."""
    one, two = tmp_path / "one", tmp_path / "two"
    run_cli(*MC, "--out", str(one), check=True)
    proc = run_cli(*MC, "--out", str(two), "--workers", "2", check=True)
    assert "on 2 local Dask workers" in proc.stdout
    assert (one / "metrics.json").read_bytes() == (two / "metrics.json").read_bytes()
    data = json.loads((one / "metrics.json").read_text())
    assert list(data) == ["plants", "summary"]
    assert len(data["plants"]) == 2
    for p in data["plants"]:
        assert list(p) == ["params", "results"]
        assert list(p["params"]) == ["plant.T2", "plant.Tc", "plant.eps", "plant.seed"]
        assert 0.5 * 0.203 <= p["params"]["plant.T2"] <= 2 * 0.203
        assert list(p["results"]) == ["kalman", "nn_ff"]
        assert all(list(m) == KEYS for m in p["results"].values())
    assert len({p["params"]["plant.seed"] for p in data["plants"]}) == 2
    for s in data["summary"].values():
        assert list(s) == ["eq12_w2", "eq12_ms", "itae", "stable_share"]
        assert all(list(s[k]) == ["p50", "p95", "max"] for k in ("eq12_w2", "eq12_ms", "itae"))
        assert s["eq12_w2"]["p50"] <= s["eq12_w2"]["p95"] <= s["eq12_w2"]["max"]
        assert 0 <= s["stable_share"] <= 1
    for f in ("table.md", "montecarlo_hist.png", "montecarlo_cdf.png"):
        assert (one / f).stat().st_size > 0


@pytest.mark.timeout(600)
def test_fig8_same_bytes_on_one_process_and_two_workers(tmp_path: Path) -> None:
    """fig8 with two sources, cut short: --workers 2 writes the same metrics.json."""
    args = ("experiment", "fig8", "--sources", "true,kalman", "--duration", "0.3")
    run_cli(*args, "--out", str(tmp_path / "one"), check=True)
    run_cli(*args, "--out", str(tmp_path / "two"), "--workers", "2", check=True)
    assert ((tmp_path / "one" / "metrics.json").read_bytes()
            == (tmp_path / "two" / "metrics.json").read_bytes())


@pytest.mark.parametrize("vary, word", [
    ("plant.T2=0.5", "is not a range"),
    ("plant.T2=2:0.5", "0 <= LO <= HI"),
    ("plant.T2=log:0:2", "LO > 0"),
    ("plant.ppr=0.5:2", "unknown parameter 'plant.ppr'"),
    ("plant.T2=0.5:2,plant.T2=1:2", "given twice"),
    ("controller.w0=0.5:2", "unknown parameter"),
])
def test_bad_vary_is_one_line_exit_2(tmp_path: Path, vary: str, word: str) -> None:
    """A bad --vary spec: one line naming what was expected, exit 2, nothing written."""
    out = tmp_path / "mc"
    proc = run_cli("experiment", "montecarlo", "--out", str(out), "--vary", vary)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and word in proc.stderr, proc.stderr
    assert not out.exists()


def test_bad_parameter_fails_at_once_naming_the_task(tmp_path: Path) -> None:
    """T2 drawn as 0: the first plant fails on its input, named, exit 2, one line."""
    proc = run_cli("experiment", "montecarlo", "--out", str(tmp_path / "mc"), "--plants",
                   "50", "--vary", "plant.T2=0:0", "--estimators", "kalman",
                   "--duration", "0.3", timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("twomass: error: task plant 0: ") and "plant.T2" in \
        proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
