"""``twomass train-all``: simulate the training and testing runs, remake every shipped model.

For each measurement preset: the ``training`` scenario (feedback from the true state,
as the paper's Fig. 1) is simulated into a bag, every recipe of ``shipped`` is trained
(and ``nn_ff_opt`` pruned from ``nn_ff``) on it, and the ``testing`` scenario, never used
for training or selection, gives the test metrics kept in each model file.

The set ``rig_robust`` (``--presets rig_robust``) is made from several ``training`` runs
on the rig with randomised plant parameters (``shipped.robust_plants``, seeded); its
networks are tested on ``testing`` of the nominal rig like the others, and on the same
scenario with T2 halved and doubled.
"""

from __future__ import annotations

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
from twomass_estimators.neural.shipped import (
    PRESETS,
    ROBUST,
    ROBUST_RUNS,
    ROBUST_SEED,
    recipes,
    robust_plants,
    robust_recipes,
)
from twomass_sim import simulate
from twomass_sim.runconfig import resolve

__all__ = ["robust_assignments", "simulate_bag", "train_all", "train_robust"]


def simulate_bag(scenario: str, preset: str, out: Path,
                 assignments: list[str] | None = None) -> Path:
    """Simulate ``scenario`` on ``preset`` with true feedback into bag ``out`` (replaced)."""
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cfg = resolve(scenario=scenario, plant=preset, feedback="true", assignments=assignments)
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
        if p not in (*PRESETS, ROBUST):
            raise ConfigError(f"preset {p!r}: expected one of {', '.join(PRESETS)}, "
                              f"{ROBUST}")
    root = models or MODELS_DIR
    for preset in presets:
        if preset == ROBUST:
            train_robust(work=work, models=root, restarts=restarts)
            continue
        train_bag = simulate_bag("training", preset, work / f"training_{preset}")
        test_bag = simulate_bag("testing", preset, work / f"testing_{preset}")
        runs = load_runs([train_bag])
        made: dict[tuple[str, str], NeuralModel] = {}
        for recipe in recipes(preset):
            for target in ("w2", "ms"):
                cfg = recipe.config(target, restarts)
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
                modelfile.save(model, path, force=True)  # remakes the set
                t = model.metrics["test"]
                print(f"{preset:5s} {recipe.name:9s} {target}: {model.connections:2d} "
                      f"connections, testing eq. 12 {t['eq12_percent']:.4f} %, max "
                      f"{t['max_abs']:.4f} p.u. -> {path}", flush=True)


def robust_assignments(factors: dict[str, float], seed: int) -> list[str]:
    """``--set`` lines of one randomised training plant: factors of the rig's values."""
    from twomass_plant.params import preset as plant_preset

    nominal = plant_preset("rig")
    return [f"plant.{name}={getattr(nominal, name) * f!r}" for name, f in factors.items()] \
        + [f"plant.seed={seed}"]


def train_robust(*, work: Path, models: Path | None = None, restarts: int | None = None,
                 runs: int = ROBUST_RUNS, seed: int = ROBUST_SEED,
                 names: tuple[str, ...] | None = None,
                 targets: tuple[str, ...] = ("w2", "ms")) -> None:
    """Make the ``rig_robust`` set from ``runs`` training runs on randomised rig plants.

    ``names`` and ``targets`` make only some of its files (several processes can then
    share the work, each with its own ``work`` folder).
    """
    root = models or MODELS_DIR
    plants = robust_plants(runs, seed)
    bags = []
    for i, factors in enumerate(plants):
        bags.append(simulate_bag("training", "rig", work / f"training_{ROBUST}_{i}",
                                 robust_assignments(factors, seed=i)))
        print(f"{ROBUST} training run {i}: " + ", ".join(
            f"{k} x{v:.3f}" for k, v in factors.items()), flush=True)
    tests = {"1": simulate_bag("testing", "rig", work / f"testing_{ROBUST}_1")}
    for f in ("0.5", "2"):
        tests[f] = simulate_bag("testing", "rig", work / f"testing_{ROBUST}_{f}",
                                robust_assignments({"T2": float(f)}, seed=0))
    data = load_runs(bags)
    for recipe in robust_recipes():
        if names is not None and recipe.name not in names:
            continue
        for target in targets:
            cfg = recipe.config(target, restarts)
            model = train_one(data, cfg)
            model.training["preset"] = "rig"
            model.training["name"] = recipe.name
            model.training["set"] = ROBUST
            model.training["randomised_plants"] = {
                "ranges": "factors of the rig preset's nominal values; T2 and Tc "
                          "log-uniform, the others uniform, T2 stratified",
                "seed": seed, "runs": plants}
            model.metrics["test"] = {**_test_metrics(model, tests["1"]),
                                     "bag": "testing scenario, nominal rig"}
            for f in ("0.5", "2"):
                model.metrics[f"test_T2x{f}"] = {**_test_metrics(model, tests[f]),
                                                 "bag": f"testing scenario, rig, T2 x{f}"}
            path = root / ROBUST / f"{recipe.name}_{target}.json"
            modelfile.save(model, path, force=True)  # remakes the set
            t = [model.metrics[k]["eq12_percent"] for k in ("test_T2x0.5", "test",
                                                            "test_T2x2")]
            print(f"{ROBUST} {recipe.name} {target}: {model.connections} connections, "
                  f"testing eq. 12 at T2 x0.5 / x1 / x2: {t[0]:.4f} / {t[1]:.4f} / "
                  f"{t[2]:.4f} % -> {path}", flush=True)
