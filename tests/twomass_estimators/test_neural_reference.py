"""The shipped model sets give the estimates they gave when their reference was stored.

The reference is the sample-by-sample output (the node's path) of every shipped
estimator of both model sets on ``bags/testing_rig.bag`` (see ``bags/make.sh``), every
10th sample of [w2_hat; ms_hat], in ``data/shipped_estimates.npz``.

It is compared with a tolerance, not bit for bit: the forward pass (eq. 11) and the
input filters (eq. 10) go through numpy's matrix products (OpenBLAS, whose kernel
depends on the CPU) and numpy's tanh (whose SIMD kernel depends on the CPU too). Swapping
the BLAS kernel moved estimates by at most 1.2e-13 p.u. here, numpy's AVX2 against its
baseline kernels by 9e-16. TOL = 1e-12 p.u. holds that with room, and is nine orders
under one encoder count (1.15e-3 p.u.) and seven under the 1e-5 p.u. to which eq. 12
figures are quoted: any change to the inputs or the forward pass that matters fails
here. When a model file or the reference bag is rebuilt on purpose, rewrite the
reference with ``write_reference``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from twomass_estimators.base import run_open_loop
from twomass_estimators.neural import modelfile
from twomass_estimators.neural.dataset import RunArrays, load_runs
from twomass_estimators.neural.register import create, model_paths

pytestmark = pytest.mark.pinned

BAG = Path(__file__).resolve().parents[2] / "bags" / "testing_rig.bag"
REFERENCE = Path(__file__).resolve().parent / "data" / "shipped_estimates.npz"
KEYS = [f"{preset}/{name}" for preset in ("clean", "rig")
        for name in ("nn_ff", "nn_cf", "nn_ff_opt", "linear")]
TOL = 1e-12  # p.u., absolute: rounding errors scale with the partial sums, O(1) p.u.
EVERY = 10  # the reference keeps every 10th sample
# (w2_hat(0), w2_hat(5000), ms_hat(0), ms_hat(5000)) [p.u.] as first pinned, on a CPU with
# AVX-512 (this reference was stored on one with AVX2 only).
SAMPLES = {
    "clean/nn_ff": (-8.704748783450178e-07, 0.6020136459106139, 0.001077136574717974,
                    0.17376185179704084),
    "clean/nn_cf": (-6.878813448404734e-05, 0.6157280240619537, 0.00021453713062091328,
                    0.17601735593382006),
    "clean/nn_ff_opt": (6.179519365839825e-05, 0.6020149601811006, 0.0013516696429091146,
                        0.17428663484026852),
    "clean/linear": (-0.0005601003740345426, 0.5949748812881, 0.0024402860155036646,
                     0.18032804760357607),
    "rig/nn_ff": (0.0003323424092937233, -0.5861302800722825, -0.0025474173217673486,
                  0.6527745718027014),
    "rig/nn_cf": (-6.83802690010539e-05, -0.586618974183038, -0.0004156260947394126,
                  0.6544996416154761),
    "rig/nn_ff_opt": (-3.823441549752338e-05, -0.5864297473350257, -0.0010562257773918766,
                      0.6527277566175783),
    "rig/linear": (-0.00022121728662932467, -0.5859862449861095, 0.0023431654983853915,
                   0.6564283574936901),
}


@pytest.fixture(scope="module")
def run() -> RunArrays:
    """The reference run: the testing scenario on the rig preset, 10000 samples."""
    return load_runs([BAG])[0]


def _outputs(key: str, run: RunArrays) -> np.ndarray:
    """[w2_hat; ms_hat] of the shipped estimator ``preset/name``, sample by sample."""
    preset, name = key.split("/")
    return np.stack(run_open_loop(create(name, preset=preset), run.w1, run.me))


def write_reference(run: RunArrays, path: Path = REFERENCE) -> None:
    """Store the current estimates of every shipped estimator as the reference."""
    np.savez_compressed(path, **{k.replace("/", "."): _outputs(k, run)[:, ::EVERY]
                                 for k in KEYS})


@pytest.mark.parametrize("key", KEYS)
def test_shipped_estimates_match_the_reference(key: str, run: RunArrays) -> None:
    """Each shipped estimator reproduces its stored estimates on the reference bag to TOL."""
    y = _outputs(key, run)
    assert y.shape == (2, 10000)
    with np.load(REFERENCE) as ref:
        np.testing.assert_allclose(y[:, ::EVERY], ref[key.replace("/", ".")], rtol=0, atol=TOL)


@pytest.mark.parametrize("key", KEYS)
def test_reference_agrees_with_another_cpu(key: str) -> None:
    """The stored reference agrees to TOL with the samples first pinned on another CPU."""
    with np.load(REFERENCE) as ref:
        r = ref[key.replace("/", ".")]
    i = 5000 // EVERY
    np.testing.assert_allclose([r[0, 0], r[0, i], r[1, 0], r[1, i]], SAMPLES[key], rtol=0,
                               atol=TOL)


@pytest.mark.parametrize("key", ["clean/nn_cf", "rig/nn_ff_opt", "rig/linear"])
def test_whole_run_prediction_agrees_with_the_node(key: str, run: RunArrays) -> None:
    """The batch prediction training and pruning use equals the node's estimates."""
    preset, name = key.split("/")
    y = _outputs(key, run)
    for i, path in enumerate(model_paths(name, preset=preset)):
        m = modelfile.load(path)
        np.testing.assert_allclose(m.predict(m.design.features(run.w1, run.me)), y[i],
                                   rtol=0, atol=1e-11)
