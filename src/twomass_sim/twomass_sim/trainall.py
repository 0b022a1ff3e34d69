"""``twomass train-all``: simulate the training and testing runs, remake every shipped model.

For each measurement preset: the ``training`` scenario (feedback from the true state,
as the paper's Fig. 1) is simulated into a bag, every recipe of ``shipped`` is trained
(and ``nn_ff_opt`` pruned from ``nn_ff``) on it, and the ``testing`` scenario, never used
for training or selection, gives the test metrics kept in each model file.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
from pathlib import Path

from twomass_common.errors import ConfigError
from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural import modelfile
from twomass_estimators.neural.dataset import load_runs
from twomass_estimators.neural.modelfile import NeuralModel
from twomass_estimators.neural.progress import prune_one, train_one
from twomass_estimators.neural.prune import PruneConfig
from twomass_estimators.neural.register import MODELS_DIR
from twomass_estimators.neural.shipped import PRESETS, recipes
from twomass_sim import simulate
from twomass_sim.runconfig import resolve

__all__ = ["simulate_bag", "train_all"]


def simulate_bag(scenario: str, preset: str, out: Path) -> Path:
    """Simulate ``scenario`` on ``preset`` with true feedback into bag ``out`` (replaced)."""
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cfg = resolve(scenario=scenario, plant=preset, feedback="true")
    summary = simulate.run(cfg)
    simulate.write_run(out, cfg, summary.result, source="train-all")
    return out


def _test_metrics(model: NeuralModel, test_bag: Path) -> dict[str, float]:
    run = load_runs([test_bag])[0]
    X = model.design.features(run.w1, run.me)
    return eq12(run.target(model.target), model.predict(X))


def train_all(presets: list[str], *, work: Path, models: Path | None = None,
              restarts: int | None = None) -> None:
    """Make the model set of every preset in ``presets`` into ``models/<preset>/``."""
    for p in presets:
        if p not in PRESETS:
            raise ConfigError(f"preset {p!r}: expected one of {', '.join(PRESETS)}")
    root = models or MODELS_DIR
    for preset in presets:
        train_bag = simulate_bag("training", preset, work / f"training_{preset}")
        test_bag = simulate_bag("testing", preset, work / f"testing_{preset}")
        runs = load_runs([train_bag])
        made: dict[tuple[str, str], NeuralModel] = {}
        for recipe in recipes(preset):
            for target in ("w2", "ms"):
                cfg = dataclasses.replace(recipe.cfg, target=target)
                if restarts is not None:
                    cfg = dataclasses.replace(cfg, lm=dataclasses.replace(cfg.lm,
                                                                          restarts=restarts))
                if recipe.prune_from:
                    print(f"{preset} {recipe.name} {target}: pruning "
                          f"{recipe.prune_from}", file=sys.stderr)
                    model = prune_one(made[(recipe.prune_from, target)], runs,
                                      PruneConfig(), echo=True)
                else:
                    model = train_one(runs, cfg)
                model.training["preset"] = preset
                model.training["name"] = recipe.name
                model.metrics["test"] = {**_test_metrics(model, test_bag),
                                         "bag": "testing scenario, same preset"}
                made[(recipe.name, target)] = model
                path = root / preset / f"{recipe.name}_{target}.json"
                modelfile.save(model, path)
                t = model.metrics["test"]
                print(f"{preset:5s} {recipe.name:9s} {target}: {model.connections:2d} "
                      f"connections, testing eq. 12 {t['eq12_percent']:.4f} %, max "
                      f"{t['max_abs']:.4f} p.u. -> {path}", flush=True)
