"""The shipped model sets load for every preset and estimate a short run well."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.twomass_estimators.neural_helpers import make_bag
from twomass_common.errors import ModelFileError
from twomass_estimators import registry
from twomass_estimators.base import run_open_loop
from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural.dataset import load_runs
from twomass_estimators.neural.register import NAMES, model_paths

# Loose bounds [%] (eq. 12, w2 / ms) on a short run; the shipped figures are far lower.
BOUNDS = {"clean": {"nn_ff": (0.5, 0.3), "nn_cf": (0.5, 0.3), "nn_ff_opt": (0.5, 0.3),
                    "linear": (1.0, 3.0)},
          "rig": {"nn_ff": (1.5, 2.0), "nn_cf": (1.5, 2.0), "nn_ff_opt": (1.5, 2.0),
                  "linear": (2.0, 4.0)}}


@pytest.mark.parametrize("preset", ["clean", "rig"])
def test_shipped_models_meet_a_loose_bound(tmp_path: Path, preset: str) -> None:
    """Every shipped estimator of a preset is registered, loads, and estimates a short run."""
    run = load_runs([make_bag(tmp_path, preset=preset)])[0]
    assert set(NAMES) <= set(registry.available())
    for name in NAMES:
        est = registry.create(name, preset=preset)
        assert est.name == name
        w2_hat, ms_hat = run_open_loop(est, run.w1, run.me)
        bw2, bms = BOUNDS[preset][name]
        assert eq12(run.w2, w2_hat)["eq12_percent"] < bw2, name
        assert eq12(run.ms, ms_hat)["eq12_percent"] < bms, name
        assert (est.connections is None) == (name == "linear")


def test_pruned_has_fewer_connections_and_ideal_uses_clean() -> None:
    """nn_ff_opt has fewer connections than nn_ff; preset ideal loads the clean set."""
    for preset in ("clean", "rig"):
        ff = registry.create("nn_ff", preset=preset).connections
        opt = registry.create("nn_ff_opt", preset=preset).connections
        assert ff is not None and opt is not None and opt < ff
    assert model_paths("nn_ff", preset="ideal") == model_paths("nn_ff", preset="clean")
    with pytest.raises(ModelFileError, match="no shipped"):
        registry.create("nn_ff", preset="lab")


def test_model_option_and_swapped_targets(tmp_path: Path) -> None:
    """model= accepts W2FILE,MSFILE; an ms model given for w2 is refused with one line."""
    w2, ms = model_paths("nn_ff", preset="clean")
    est = registry.create("nn_ff", model=f"{w2},{ms}")
    assert np.isfinite(est.step(0.1, 0.0)).all()
    with pytest.raises(ModelFileError, match="model of ms, expected a model of w2"):
        registry.create("nn_ff", model=f"{ms},{w2}")
    with pytest.raises(ModelFileError, match="expected a network model"):
        lw2, lms = model_paths("linear", preset="clean")
        registry.create("nn_ff", model=f"{lw2},{lms}")
