"""Model files: what is saved comes back; anything wrong is one ModelFileError line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from twomass_common.errors import ModelFileError
from twomass_estimators.neural import modelfile
from twomass_estimators.neural.arch import Arch
from twomass_estimators.neural.features import InputDesign
from twomass_estimators.neural.modelfile import NeuralModel
from twomass_estimators.neural.norm import Normalisation


def _model(arch: str = "ff", target: str = "w2") -> NeuralModel:
    a = Arch(arch, 6, 8)
    rng = np.random.default_rng(0)
    mask = np.ones(a.size, bool)
    mask[3] = False
    theta = rng.normal(size=a.size) * mask
    norm = Normalisation(rng.normal(size=6), rng.uniform(0.5, 2, 6), 0.1, 0.5)
    return NeuralModel(target, a, InputDesign(3, "diff"), norm, theta, mask,
                       {"bags": ["x.bag"], "settings": {"hidden": 8}}, {"val": {}})


def test_roundtrip(tmp_path: Path) -> None:
    """Weights, mask, design, normalisation and provenance survive save and load."""
    m = _model("cf", "ms")
    p = tmp_path / "m.json"
    modelfile.save(m, p)
    back = modelfile.load(p, target="ms")
    np.testing.assert_array_equal(back.theta, m.theta)
    np.testing.assert_array_equal(back.mask, m.mask)
    assert back.design == m.design and back.arch == m.arch
    assert back.training["bags"] == ["x.bag"] and back.connections == m.connections == 70
    X = np.random.default_rng(1).normal(size=(5, 6))
    np.testing.assert_allclose(back.predict(X), m.predict(X))


def _broken(tmp_path: Path, edit: object) -> Path:
    doc = _model().to_dict()
    edit(doc)  # type: ignore[operator]
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    return p


@pytest.mark.parametrize(("edit", "match"), [
    (lambda d: d.pop("normalisation"), "missing field 'normalisation'"),
    (lambda d: d["weights"].update(W1=[[0.0] * 5] * 8), r"weights.W1 has shape \[8, 5\]"),
    (lambda d: d["arch"].update(hidden=7), "shape"),
    (lambda d: d["inputs"].update(window=4), "gives 8 inputs"),
    (lambda d: d.update(connections=3), "connections = 3"),
    (lambda d: d["mask"]["W1"][0].__setitem__(0, 0), "masked"),
    (lambda d: d["normalisation"].update(y_scale=0.0), "scales must be > 0"),
    (lambda d: d["weights"]["b1"].__setitem__(0, float("nan")),
     r"weights\.b1\[0\] is not a finite number"),
    (lambda d: d.update(format="other"), "format"),
])
def test_bad_files_are_one_line(tmp_path: Path, edit: object, match: str) -> None:
    """A wrong shape, a missing field or an inconsistent count names the file and field."""
    p = _broken(tmp_path, edit)
    with pytest.raises(ModelFileError, match=match) as info:
        modelfile.load(p)
    assert "\n" not in str(info.value) and str(p) in str(info.value)


def test_wrong_target_missing_and_not_json(tmp_path: Path) -> None:
    """A model of the other target, a missing file and bad JSON are clear errors."""
    p = tmp_path / "m.json"
    modelfile.save(_model(target="w2"), p)
    with pytest.raises(ModelFileError, match="model of w2, expected a model of ms"):
        modelfile.load(p, target="ms")
    with pytest.raises(ModelFileError, match="does not exist"):
        modelfile.load(tmp_path / "none.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="not valid JSON"):
        modelfile.load(tmp_path / "x.json")
