"""The run-time estimator: sample by sample it gives what the model gives on a whole run."""

from __future__ import annotations

import math

import numpy as np

from twomass_estimators.base import run_open_loop
from twomass_estimators.neural.arch import Arch
from twomass_estimators.neural.features import InputDesign
from twomass_estimators.neural.infer import NeuralEstimator
from twomass_estimators.neural.modelfile import NeuralModel
from twomass_estimators.neural.norm import Normalisation


def _model(target: str, arch: str, design: InputDesign, seed: int) -> NeuralModel:
    a = Arch(arch, design.n_inputs, 5)
    rng = np.random.default_rng(seed)
    mask = rng.random(a.size) > 0.2
    norm = Normalisation(rng.normal(size=a.d), rng.uniform(0.5, 2, a.d), 0.2, 0.7)
    return NeuralModel(target, a, design, norm, rng.normal(size=a.size) * mask, mask)


def test_step_equals_batch_prediction() -> None:
    """Shared and separate input designs, FF and CF: per-sample output = batch output."""
    rng = np.random.default_rng(0)
    w1, me = rng.normal(size=300), rng.normal(size=300)
    cases = [(InputDesign(3, "diff"), InputDesign(3, "diff"), "ff", "cf"),
             (InputDesign(3, "raw"), InputDesign(5, "laguerre", 1, 0.8), "cf", "ff")]
    for d2, ds, a2, a_s in cases:
        m2, ms = _model("w2", a2, d2, 1), _model("ms", a_s, ds, 2)
        est = NeuralEstimator("nn", m2, ms)
        w2_hat, ms_hat = run_open_loop(est, w1, me)
        np.testing.assert_allclose(w2_hat, m2.predict(d2.features(w1, me)), atol=1e-10)
        np.testing.assert_allclose(ms_hat, ms.predict(ds.features(w1, me)), atol=1e-10)
        assert est.connections == m2.connections + ms.connections


def test_first_samples_defined_and_nan_not_kept() -> None:
    """Samples 0 and 1 give finite estimates; a NaN input gives NaN once, history intact."""
    d = InputDesign(3, "diff")
    est = NeuralEstimator("nn", _model("w2", "ff", d, 1), _model("ms", "ff", d, 2))
    est.reset()
    first = [est.step(0.1, 0.2), est.step(0.1, 0.2)]
    assert all(math.isfinite(v) for pair in first for v in pair)
    ref = NeuralEstimator("nn", _model("w2", "ff", d, 1), _model("ms", "ff", d, 2))
    ref.reset()
    ref.step(0.1, 0.2)
    ref.step(0.1, 0.2)
    assert all(math.isnan(v) for v in est.step(math.nan, 0.2))
    assert est.step(0.3, 0.1) == ref.step(0.3, 0.1)


def test_inference_path_imports_no_torch() -> None:
    """Creating and stepping a shipped network estimator never imports torch."""
    import subprocess
    import sys

    code = ("import sys\nfrom twomass_estimators import registry\n"
            "e = registry.create('nn_ff_opt', preset='rig')\ne.reset()\ne.step(0.1, 0.2)\n"
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_bridge_fills_the_windows_on_a_line() -> None:
    """A bridged gap pushes the missed samples: w1 on the line between the held sample and
    the next, me at the next one's value (the held command, as the torque loop makes it)."""
    from twomass_estimators.neural.register import create

    a, b = create("nn_ff_opt"), create("nn_ff_opt")
    for e in (a, b):
        e.reset()
        e.step(0.1, 0.2)
    for w1 in (0.125, 0.15, 0.175):
        a.step(w1, 0.3)
    assert b.bridge(3) and b.valid
    # Equal up to the rounding of the interpolated samples.
    assert np.allclose(a.step(0.2, 0.3), b.step(0.2, 0.3), rtol=0, atol=1e-12)
    assert not b.bridge(b.max_gap + 1) and not b.valid
