"""The rig_robust set: nn_ff_robust and nn_cf_robust load, step, and say how they were made."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tests.twomass_estimators.neural_helpers import make_bag
from twomass_estimators import registry
from twomass_estimators.base import run_open_loop
from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural.dataset import load_runs
from twomass_estimators.neural.register import MODELS_DIR, ROBUST_NAMES, model_paths
from twomass_estimators.neural.shipped import (
    ROBUST_DITHER_ME,
    ROBUST_DITHER_W1,
    ROBUST_RANGES,
    robust_plants,
)
from twomass_estimators.neural.train import TrainConfig, dithered


@pytest.mark.parametrize("name", ROBUST_NAMES)
def test_robust_networks_load_and_estimate_a_short_run(tmp_path: Path, name: str) -> None:
    """Registered, built from the rig_robust files for any preset, finite and close on a run."""
    assert name in registry.available()
    assert model_paths(name, preset="clean") == model_paths(name, preset="rig")
    assert model_paths(name)[0].parent == MODELS_DIR / "rig_robust"
    est = registry.create(name, preset="rig")
    assert est.name == name and est.connections is not None and est.connections > 55
    run = load_runs([make_bag(tmp_path, preset="rig")])[0]
    w2_hat, ms_hat = run_open_loop(est, run.w1, run.me)
    assert eq12(run.w2, w2_hat)["eq12_percent"] < 1.5
    assert eq12(run.ms, ms_hat)["eq12_percent"] < 2.0
    est.reset()
    assert all(math.isfinite(v) for v in est.step(0.1, 0.2))


# The log-uniform draws pass through numpy's exp and log, whose SIMD kernels differ in the
# last bit between CPUs (AVX-512, AVX2, baseline): the recorded factors are compared to
# 1e-12 relative, four orders above one ulp and far under any tolerance of a drive.
DRAW_RTOL = 1e-12


@pytest.mark.pinned
@pytest.mark.parametrize("name", ROBUST_NAMES)
def test_robust_model_files_record_the_randomised_plants(name: str) -> None:
    """Each file names its set, the drawn plants (within the stated ranges) and test figures."""
    for path in model_paths(name):
        doc = json.loads(path.read_text())
        t = doc["training"]
        assert t["set"] == "rig_robust" and t["name"] == name
        runs = t["randomised_plants"]["runs"]
        drawn = robust_plants(len(runs), t["randomised_plants"]["seed"])
        assert [sorted(r) for r in runs] == [sorted(r) for r in drawn]
        assert runs == [pytest.approx(r, rel=DRAW_RTOL, abs=0) for r in drawn]
        assert runs[0] == {k: 1.0 for k in ROBUST_RANGES}
        lo, hi = ROBUST_RANGES["T2"]
        assert all(lo <= r["T2"] <= hi for r in runs)
        assert min(r["T2"] for r in runs) < 0.55 and max(r["T2"] for r in runs) > 2.0
        assert len(t["bags"]) == len(runs)
        for key in ("test", "test_T2x0.5", "test_T2x2"):
            assert 0 < doc["metrics"][key]["eq12_percent"] < 2.0


def test_dithered_inputs_are_seeded_and_leave_the_targets(tmp_path: Path) -> None:
    """Noise of the stated std on w1 and me only, the same for the same seed; 0 is no copy."""
    run = load_runs([make_bag(tmp_path, preset="rig")])[0]
    cfg = TrainConfig(dither_w1=0.001, dither_me=0.01)
    a, b = dithered([run], cfg)[0], dithered([run], cfg)[0]
    assert np.array_equal(a.w1, b.w1) and np.array_equal(a.me, b.me)
    assert np.std(a.w1 - run.w1) == pytest.approx(0.001, rel=0.1)
    assert np.std(a.me - run.me) == pytest.approx(0.01, rel=0.1)
    assert a.w2 is run.w2 and a.ms is run.ms
    assert dithered([run], TrainConfig())[0] is run


def test_load_speed_networks_record_their_dither() -> None:
    """The w2 networks were trained on dithered inputs, the ms networks on the measurements."""
    for name in ROBUST_NAMES:
        w2, ms = (json.loads(p.read_text())["training"]["settings"] for p in model_paths(name))
        assert (w2["dither_w1"], w2["dither_me"]) == (ROBUST_DITHER_W1, ROBUST_DITHER_ME)
        assert (ms["dither_w1"], ms["dither_me"]) == (0.0, 0.0)
