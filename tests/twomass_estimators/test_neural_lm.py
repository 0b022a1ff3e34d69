"""Levenberg-Marquardt, restarts and pruning on problems whose answer is known."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from twomass_estimators.neural.dataset import RunArrays
from twomass_estimators.neural.lm import LMConfig, best_of, fit, train_restarts
from twomass_estimators.neural.nets import NetSpec


def _teacher(arch: str, n: int = 600, seed: int = 1) -> tuple[NetSpec, np.ndarray, np.ndarray]:
    spec = NetSpec(arch, 3, 3)
    rng = np.random.default_rng(seed)
    theta = rng.normal(0, 1.0, spec.size)
    X = rng.uniform(-1, 1, (n, 3))
    return spec, X, spec.predict(theta, X)


def test_lm_fits_a_representable_function() -> None:
    """Data made by a 3-3-1 network is fitted by LM to near machine precision."""
    spec, X, y = _teacher("ff")
    cfg = LMConfig(epochs=150, restarts=2, max_fail=150)
    res = train_restarts(spec, np.ones(spec.size, bool), X[:400], y[:400], X[400:], y[400:],
                         cfg)
    assert res.val_mse < 1e-12 * float(np.var(y)) + 1e-14


def test_jacobian_matches_finite_differences() -> None:
    """The analytic Jacobian of FF and CF equals central differences."""
    import torch

    for arch in ("ff", "cf"):
        spec = NetSpec(arch, 3, 4)
        rng = np.random.default_rng(2)
        th = rng.normal(size=spec.size)
        X = rng.normal(size=(20, 3))
        _, J = spec.jacobian(torch.tensor(th), torch.tensor(X))
        num = np.empty((spec.size, 20))
        for i in range(spec.size):
            d = np.zeros(spec.size)
            d[i] = 1e-6
            num[i] = (spec.predict(th + d, X) - spec.predict(th - d, X)) / 2e-6
        np.testing.assert_allclose(J.numpy(), num, atol=1e-7)


def test_masked_weights_stay_zero_and_training_is_seeded() -> None:
    """Pruned weights remain exactly zero; the same seed gives the same weights."""
    spec, X, y = _teacher("cf")
    mask = np.ones(spec.size, bool)
    mask[[0, 5, spec.size - 1]] = False
    cfg = LMConfig(epochs=40, restarts=2, seed=7)
    a = train_restarts(spec, mask, X, y, X, y, cfg)
    b = train_restarts(spec, mask, X, y, X, y, cfg)
    assert np.all(a.theta[~mask] == 0.0)
    np.testing.assert_array_equal(a.theta, b.theta)
    r = fit(spec, spec.init(np.random.default_rng(0)), mask, X, y, X, y, cfg)
    assert r.log[-1] < r.log[0]


def test_pruning_only_ever_lowers_the_error() -> None:
    """Section 4 procedure: each kept step has fewer connections and a lower error."""
    from twomass_estimators.neural.arch import Arch
    from twomass_estimators.neural.features import InputDesign
    from twomass_estimators.neural.modelfile import NeuralModel
    from twomass_estimators.neural.norm import Normalisation
    from twomass_estimators.neural.prune import PruneConfig, prune

    rng = np.random.default_rng(5)
    n = 1500
    w1 = np.cumsum(rng.normal(0, 0.01, n))
    me = rng.normal(0, 0.3, n)
    w2 = 0.8 * w1 + 0.1 * np.tanh(3 * me)  # needs few of the 65 connections
    run = RunArrays("synthetic", "clean", np.arange(n) * 1e-3, w1, me, w2, w1 * 0)
    design = InputDesign(3, "diff")
    X = design.features(w1, me)
    norm = Normalisation.fit(X, w2)
    arch = Arch("ff", 6, 8)
    spec = NetSpec("ff", 6, 8)
    Xn, yn = (X - norm.x_offset) / norm.x_scale, (w2 - norm.y_offset) / norm.y_scale
    res = fit(spec, spec.init(np.random.default_rng(1)), np.ones(spec.size, bool), Xn, yn,
              Xn, yn, LMConfig(epochs=30))
    model = NeuralModel("w2", arch, design, norm, res.theta, np.ones(arch.size, bool))
    cfg = PruneConfig(tries=2, lm=LMConfig(epochs=8, restarts=1))
    out = prune(model, [run], cfg)
    steps = out.history
    assert len(steps) >= 2
    for a, b in itertools.pairwise(steps):
        assert b["connections"] == a["connections"] - 1
        assert b["error"] < a["error"]
    assert out.connections == steps[-1]["connections"] < 65


def test_restarts_run_apart_pick_the_same_best_as_the_loop() -> None:
    """Each restart alone (``only``) gives the loop's result for it, and ``best_of`` the
    loop's choice: train-all runs a network's restarts as separate tasks."""
    spec, X, y = _teacher("ff", n=300)
    cfg = LMConfig(epochs=20, restarts=3, seed=4)
    mask = np.ones(spec.size, bool)
    loop = train_restarts(spec, mask, X, y, X, y, cfg)
    apart = [train_restarts(spec, mask, X, y, X, y, cfg, only=r) for r in range(3)]
    assert [a.restart for a in apart] == [0, 1, 2]
    best = best_of(apart)
    assert best.restart == loop.restart
    assert np.array_equal(best.theta, loop.theta)
    with pytest.raises(ValueError, match="restart 3: expected 0 to 2"):
        train_restarts(spec, mask, X, y, X, y, cfg, only=3)
