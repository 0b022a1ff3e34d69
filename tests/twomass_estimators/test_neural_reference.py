"""The shipped model sets give, bit for bit, the estimates they gave when they were trained.

The reference is the sample-by-sample output (the node's path) of every shipped
estimator of both model sets on ``bags/testing_rig.bag`` (see ``bags/make.sh``), hashed
as little-endian float64 [w2_hat; ms_hat]. A change to the input vector (eq. 10) or the
forward pass (eq. 11) that moves a single bit of one estimate fails here; the stored
samples say whether the change is rounding or a real difference. When a model file or
the reference bag is rebuilt on purpose, recompute the figures with ``_outputs``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from twomass_estimators.base import run_open_loop
from twomass_estimators.neural import modelfile
from twomass_estimators.neural.dataset import RunArrays, load_runs
from twomass_estimators.neural.register import create, model_paths

BAG = Path(__file__).resolve().parents[2] / "bags" / "testing_rig.bag"

SHA256 = {
    "clean/nn_ff": "8732d2fea32e8602084ba0f59e5341e2151ddc678a6f6eaff6dcd78a7a24d4b5",
    "clean/nn_cf": "4ea005d4b09838f8c4024b24cbe03f05a75b0f5c41cc0f4054a658016dc08e07",
    "clean/nn_ff_opt": "b3b6c1eed7b9d34b5632eb41eebf8b93f176850d689b5d899ee96f4b2ce05247",
    "clean/linear": "ce6dcc4a0edac72c6c162582f897e17433cc562d9a4eefe68378c0eb8af15f3c",
    "rig/nn_ff": "4cb056464508c8035f7e9093ed84ea8ed61d71680aeb57b324431257ea957478",
    "rig/nn_cf": "406d980b22c2caeef21aedb67aa9438aed68974522c7b60cf33ab611e80e6662",
    "rig/nn_ff_opt": "89d3c8728c4a0c7c6bd132111c7272b084d53d572ed21d4d46943ca0bed7d84e",
    "rig/linear": "456c2902873093b5777f85b03ff1ab04b9ea9fbdcde7d7793e35c9ebcd18e222",
}
# (w2_hat(0), w2_hat(5000), ms_hat(0), ms_hat(5000)) [p.u.] of the same runs.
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


@pytest.mark.parametrize("key", sorted(SHA256))
def test_shipped_estimates_are_bit_identical(key: str, run: RunArrays) -> None:
    """Each shipped estimator reproduces its stored estimates on the reference bag exactly."""
    y = _outputs(key, run)
    assert y.shape == (2, 10000)
    np.testing.assert_allclose(y[:, [0, 5000]].ravel(), SAMPLES[key], rtol=0, atol=1e-12)
    assert hashlib.sha256(y.astype("<f8").tobytes()).hexdigest() == SHA256[key]


@pytest.mark.parametrize("key", ["clean/nn_cf", "rig/nn_ff_opt", "rig/linear"])
def test_whole_run_prediction_agrees_with_the_node(key: str, run: RunArrays) -> None:
    """The batch prediction training and pruning use equals the node's estimates."""
    preset, name = key.split("/")
    y = _outputs(key, run)
    for i, path in enumerate(model_paths(name, preset=preset)):
        m = modelfile.load(path)
        np.testing.assert_allclose(m.predict(m.design.features(run.w1, run.me)), y[i],
                                   rtol=0, atol=1e-11)
