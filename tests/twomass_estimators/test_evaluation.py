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
    for value, words in (("-1", "expected >= 0.0"), ("inf", "expected <= 1.0"),
                         ("nan", "is NaN")):
        bad = run_cli("train", "--bag", str(bag), "--arch", "ff", "--target", "ms", "--out",
                      str(m), "--dither-me", value)
        assert bad.returncode == 2 and "train.dither_me" in bad.stderr and words in bad.stderr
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


def _overflowing_model(tmp_path: Path, name: str = "nn_ff") -> Path:
    """A shipped w2 model whose finite y_scale makes every estimate overflow."""
    from twomass_estimators.neural.register import MODELS_DIR

    doc = json.loads((MODELS_DIR / "clean" / f"{name}_w2.json").read_text())
    doc["normalisation"]["y_scale"] = 1e308
    out = tmp_path / "big_w2.json"
    out.write_text(json.dumps(doc))
    return out


def test_evaluate_refuses_non_finite_estimates(bag: Path, tmp_path: Path) -> None:
    """Finite weights that overflow: one line naming the model and the first bad estimate."""
    from twomass_estimators.neural.register import MODELS_DIR

    big = _overflowing_model(tmp_path)
    out = tmp_path / "ev"
    proc = run_cli("evaluate", "--bag", str(bag), "--out", str(out), "--estimators",
                   "nn_ff", "--model", f"nn_ff={big},{MODELS_DIR / 'clean' / 'nn_ff_ms.json'}",
                   "--no-plots")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "nn_ff" in lines[0] and "big_w2.json" in lines[0] and "sample 0" in lines[0]
    assert not (out / "metrics.json").exists() and not (out / "estimates.csv").exists()


def test_metrics_json_is_strict_json(bag: Path, tmp_path: Path) -> None:
    """metrics.json parses with a reader that refuses NaN and Infinity."""
    out = tmp_path / "ev"
    run_cli("evaluate", "--bag", str(bag), "--out", str(out), "--estimators", "kalman,nn_ff",
            "--no-plots", check=True)

    def refuse(name: str) -> None:
        raise AssertionError(f"metrics.json holds {name}")

    doc = json.loads((out / "metrics.json").read_text(), parse_constant=refuse)
    assert sorted(doc["estimators"]) == ["kalman", "nn_ff"]


def test_prune_refuses_a_model_with_infinite_error(bag: Path, tmp_path: Path) -> None:
    """prune of a model whose error overflows: one line, exit 2, no model file written."""
    big = _overflowing_model(tmp_path)
    out = tmp_path / "p.json"
    proc = run_cli("prune", str(big), "--bag", str(bag), "--out", str(out), "--epochs", "2")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]  # after the progress bar's lines
    assert last.startswith("twomass: error: ") and "big_w2.json" in last and "finite" in last
    assert not out.exists()


def test_model_files_hold_only_finite_numbers(tmp_path: Path) -> None:
    """save refuses NaN or infinity anywhere (weights, metrics); load refuses it too."""
    import math

    import numpy as np

    from twomass_common.errors import ModelFileError
    from twomass_estimators.neural import modelfile
    from twomass_estimators.neural.register import MODELS_DIR

    src = MODELS_DIR / "clean" / "nn_ff_w2.json"
    model = modelfile.load(src)
    model.metrics = {"val": {"eq12_percent": math.inf}}
    with pytest.raises(ModelFileError, match=r"metrics\.val\.eq12_percent"):
        modelfile.save(model, tmp_path / "a.json")
    assert not (tmp_path / "a.json").exists()
    model = modelfile.load(src)
    model.theta = model.theta.copy()
    model.theta[np.flatnonzero(model.mask)[0]] = math.nan
    with pytest.raises(ModelFileError, match="not a finite number"):
        modelfile.save(model, tmp_path / "b.json")
    for text in ("NaN", "Infinity", "1e999"):
        doc = src.read_text().replace('"metrics": {', f'"metrics": {{"x": {text}, ', 1)
        bad = tmp_path / "bad.json"
        bad.write_text(doc)
        with pytest.raises(ModelFileError, match=r"bad\.json.*metrics\.x"):
            modelfile.load(bad)
    bad.write_bytes(b"\xff\xfe{}")
    with pytest.raises(ModelFileError, match="not UTF-8"):
        modelfile.load(bad)
