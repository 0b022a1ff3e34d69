"""Eq. 11 in numpy (inference) and in torch (training) are the same function."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from twomass_estimators.neural.arch import Arch, forward, stack
from twomass_estimators.neural.nets import NetSpec

CASES = [("ff", 6, 8), ("cf", 6, 8), ("ff", 16, 3), ("cf", 16, 3), ("linear", 6, 0),
         ("ff", 1, 1)]


def _random(arch: str, d: int, h: int, seed: int) -> tuple[NetSpec, np.ndarray, np.ndarray]:
    """A spec, weights with about a quarter of the connections pruned, and input rows."""
    spec = NetSpec(arch, d, h)
    rng = np.random.default_rng(seed)
    mask = rng.random(spec.size) > 0.25
    theta = rng.normal(0.0, 1.0, spec.size) * mask
    X = rng.normal(0.0, 1.5, (400, d))
    return spec, theta, X


@pytest.mark.parametrize(("arch", "d", "h"), CASES)
def test_torch_forward_equals_numpy_forward(arch: str, d: int, h: int) -> None:
    """Random weights and masks: torch's outputs and numpy's agree to 1e-12 (float64)."""
    for seed in range(5):
        spec, theta, X = _random(arch, d, h, seed)
        y_np = spec.predict(theta, X)
        y_t = spec.forward(torch.from_numpy(theta), torch.from_numpy(X)).numpy()
        y_j, _ = spec.jacobian(torch.from_numpy(theta), torch.from_numpy(X))
        assert y_np.shape == y_t.shape == (400,)
        np.testing.assert_allclose(y_t, y_np, rtol=0, atol=1e-12)
        np.testing.assert_allclose(y_j.numpy(), y_np, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("arch", "d", "h"), CASES)
def test_every_connection_is_where_both_read_it(arch: str, d: int, h: int) -> None:
    """One weight at a time: numpy and torch see the same part move the output."""
    spec, theta, X = _random(arch, d, h, 7)
    theta[:] = np.random.default_rng(8).normal(size=spec.size)
    Xt = torch.from_numpy(X)
    base_np, base_t = spec.predict(theta, X), spec.forward(torch.from_numpy(theta), Xt)
    for i in range(spec.size):
        bumped = theta.copy()
        bumped[i] += 0.5
        d_np = spec.predict(bumped, X) - base_np
        d_t = (spec.forward(torch.from_numpy(bumped), Xt) - base_t).numpy()
        assert np.abs(d_np).max() > 0, i  # no weight of the layout is ignored
        np.testing.assert_allclose(d_t, d_np, rtol=0, atol=1e-12)


def test_direct_weights_only_in_cf_and_linear() -> None:
    """CF = FF + Wd x: with the direct weights zeroed, CF gives FF's outputs."""
    ff, theta, X = _random("ff", 6, 4, 3)
    cf = Arch("cf", 6, 4)
    assert cf.size == ff.size + 6 and ff.n_direct == 0
    parts = cf.split(np.zeros(cf.size))
    for k, v in ff.split(theta).items():
        if k != "Wd":
            parts[k][...] = v
    np.testing.assert_array_equal(cf.predict(cf.join(parts), X), ff.predict(theta, X))


def test_stacked_networks_equal_each_alone() -> None:
    """Two networks stacked for one product give each network's own outputs."""
    a, ta, X = _random("ff", 6, 5, 1)
    b, tb, _ = _random("cf", 6, 3, 2)
    both = stack([a.split(ta), b.split(tb)], 6)
    Y = forward(both, X)
    np.testing.assert_allclose(Y[:, 0], a.predict(ta, X), rtol=0, atol=1e-12)
    np.testing.assert_allclose(Y[:, 1], b.predict(tb, X), rtol=0, atol=1e-12)
    np.testing.assert_allclose(forward(both, X[17]), Y[17], rtol=0, atol=1e-12)
