"""Input designs: the batch rows used in training equal what the node builds per sample."""

from __future__ import annotations

import numpy as np
import pytest

from twomass_common.errors import ModelFileError
from twomass_estimators.neural.features import InputDesign, InputStream

DESIGNS = [InputDesign(3, "raw"), InputDesign(3, "diff"), InputDesign(4, "diff", 5),
           InputDesign(6, "laguerre", 1, 0.85)]


@pytest.mark.parametrize("design", DESIGNS, ids=lambda d: d.label())
def test_stream_equals_batch(design: InputDesign) -> None:
    """Sample-by-sample inputs equal the whole-run matrix, from sample 0 on."""
    rng = np.random.default_rng(3)
    w1, me = rng.standard_normal(200), rng.standard_normal(200)
    X = design.features(w1, me)
    s = InputStream(design)
    Y = np.array([s.push(float(a), float(b)).copy() for a, b in zip(w1, me, strict=True)])
    assert X.shape == (200, design.n_inputs)
    np.testing.assert_allclose(Y, X, rtol=0, atol=1e-12)
    s.reset()
    np.testing.assert_allclose(s.push(float(w1[0]), float(me[0])), X[0], atol=1e-12)


def test_raw_design_is_eq10() -> None:
    """raw3 is W = [w1(k), w1(k-1), w1(k-2), me(k), me(k-1), me(k-2)]; the past holds sample 0."""
    w1 = np.array([1.0, 2.0, 3.0, 4.0])
    me = np.array([10.0, 20.0, 30.0, 40.0])
    X = InputDesign(3, "raw").features(w1, me)
    np.testing.assert_array_equal(X[3], [4, 3, 2, 40, 30, 20])
    np.testing.assert_array_equal(X[0], [1, 1, 1, 10, 10, 10])
    np.testing.assert_array_equal(X[1], [2, 1, 1, 20, 10, 10])


def test_diff_design_is_differences() -> None:
    """diff3 holds x(k), x(k) - x(k-1), x(k) - 2 x(k-1) + x(k-2)."""
    w1 = np.array([1.0, 2.0, 4.0, 8.0])
    X = InputDesign(3, "diff").features(w1, np.zeros(4))
    np.testing.assert_allclose(X[3, :3], [8.0, 4.0, 2.0])


def test_laguerre_starts_at_steady_state() -> None:
    """A constant input gives constant Laguerre inputs from sample 0: no start-up transient."""
    d = InputDesign(5, "laguerre", 1, 0.8)
    X = d.features(np.full(50, 0.3), np.full(50, -0.2))
    np.testing.assert_allclose(X, np.repeat(X[:1], 50, axis=0), atol=1e-12)


@pytest.mark.parametrize("kw", [{"window": 0}, {"form": "fft"}, {"form": "laguerre"},
                                {"block": 0}])
def test_bad_design_is_one_error(kw: dict) -> None:  # type: ignore[type-arg]
    """An impossible design is a ModelFileError naming the field."""
    with pytest.raises(ModelFileError, match="expected"):
        InputDesign(**kw)


def test_one_default_design() -> None:
    """Training's default input design is InputDesign(): eq. 10's 3 samples, as differences."""
    from twomass_estimators.neural.train import TrainConfig

    assert TrainConfig().design() == InputDesign() == InputDesign(3, "diff", 1, 0.0)


def test_features_refuse_runs_of_two_lengths() -> None:
    """w1 and me of different lengths are refused rather than cut to the shorter."""
    with pytest.raises(ValueError, match="one length"):
        InputDesign().features(np.zeros(5), np.zeros(4))
