"""``twomass evaluate``, ``train``, ``prune`` and ``study`` as a user runs them."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from tests.conftest import run_cli
from tests.twomass_estimators.neural_helpers import make_bag
from twomass_estimators import registry
from twomass_estimators.evaluation.metrics import eq12


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short clean run."""
    return make_bag(tmp_path_factory.mktemp("eval"), preset="clean")


def test_evaluate_writes_the_issue_shapes(bag: Path, tmp_path: Path) -> None:
    """metrics.json, estimates.csv, the table and the plots, for every estimator."""
    out = tmp_path / "ev"
    proc = run_cli("evaluate", "--bag", str(bag), "--out", str(out), check=True)
    names = registry.available()
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc) == ["estimators"] and sorted(doc["estimators"]) == names
    for name, m in doc["estimators"].items():
        assert set(m["w2"]) == set(m["ms"]) == {"eq12_percent", "max_abs"}
        if name.startswith("nn_"):
            assert isinstance(m["connections"], int) and m["connections"] > 0
        if name == "linear":
            assert m["connections"] is None
        if "kalman" in names:
            assert set(m["ms_vs_kalman"]) == {"eq12_percent", "max_abs"}
        assert name in proc.stdout
    with (out / "estimates.csv").open() as fh:
        header = next(csv.reader(fh))
    assert header[:3] == ["t", "w2", "ms"]
    assert header[3:] == [f"{n}.{s}" for n in names for s in ("w2", "ms")]
    assert (out / "errors.png").stat().st_size > 0 and (out / "nn_ff.png").exists()


def test_train_then_prune_cli(bag: Path, tmp_path: Path) -> None:
    """train writes a model file that prune reads; bad input is one line and exit 2."""
    m = tmp_path / "m.json"
    run_cli("train", "--bag", str(bag), "--arch", "ff", "--target", "ms", "--out", str(m),
            "--restarts", "1", "--epochs", "25", "--hidden", "3", check=True)
    p = tmp_path / "p.json"
    proc = run_cli("prune", str(m), "--bag", str(bag), "--out", str(p), "--epochs", "5",
                   check=True)
    doc = json.loads(p.read_text())
    assert doc["history"][0]["connections"] == 25 and doc["connections"] <= 25
    assert "step  0: 25 connections" in proc.stdout
    bad = run_cli("train", "--bag", str(bag), "--arch", "rbf", "--target", "ms", "--out",
                  str(m))
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0
    assert "twomass: error:" in bad.stderr and "rbf" in bad.stderr
    other = run_cli("evaluate", "--bag", str(bag), "--out", str(tmp_path / "x"),
                    "--estimators", "nn_ff", "--model", f"nn_ff={m},{m}")
    assert other.returncode == 2 and "expected a model of w2" in other.stderr
    missing = run_cli("evaluate", "--bag", str(tmp_path / "none"), "--out", str(tmp_path))
    assert missing.returncode == 2 and "does not exist" in missing.stderr


def test_eq12() -> None:
    """Eq. 12 is the mean absolute error in per cent; a NaN estimate cannot look good."""
    r = eq12([0.0, 1.0, 2.0], [0.01, 0.98, 2.0])
    assert r["eq12_percent"] == pytest.approx(1.0) and r["max_abs"] == pytest.approx(0.02)
    assert eq12([0.0, 1.0], [0.0, float("nan")])["eq12_percent"] != 0.0
