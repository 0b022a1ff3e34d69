"""``twomass train-all --params PLANT.yaml --out DIR``: the estimators of an identified plant.

The ``training`` and ``testing`` scenarios are simulated on the plant of the parameter
file (over the ``rig`` preset: its encoders and torque noise, unless the file sets
them), the networks of the ``rig`` set are trained on it (``recipes``), and the model
observers (kalman, kalman_adaptive, luenberger) get parameter files with the plant's
constants. Every file goes into DIR, so ``--model DIR`` gives any estimator its model.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from twomass_common.config import load_yaml_mapping
from twomass_common.errors import ConfigError
from twomass_estimators.neural import modelfile
from twomass_estimators.neural.dataset import load_runs
from twomass_estimators.neural.modelfile import NeuralModel
from twomass_estimators.neural.progress import prune_one, train_one
from twomass_estimators.neural.prune import PruneConfig
from twomass_estimators.neural.shipped import recipes
from twomass_sim import simulate
from twomass_sim.runconfig import resolve
from twomass_sim.trainall import _test_metrics

__all__ = ["OBSERVERS", "observer_settings", "train_for_plant"]

OBSERVERS = ("kalman", "kalman_adaptive", "luenberger")
PRESET = "rig"  # the measurement preset the set is made for (quantised encoders)


def observer_settings(params_file: str | Path) -> dict[str, float | bool]:
    """The observers' model fields (eqs. 1-3, torque loop, motor friction) of a plant file."""
    cfg = resolve(scenario="step", plant=PRESET, params_file=params_file)
    p = cfg.plant
    return {"T1": p.T1, "T2": p.T2, "Tc": p.Tc, "Ts": p.Ts, "Tm": p.Tm,
            "mean_speed": p.ppr > 0, "mf1_c": p.mf1_c, "mf1_v": p.mf1_v,
            "w_stick": p.w_stick}


def _simulate(scenario: str, params_file: Path, out: Path) -> Path:
    if out.exists():
        raise ConfigError(f"bag '{out}' already exists (expected a new output folder)")
    cfg = resolve(scenario=scenario, plant=PRESET, feedback="true", params_file=params_file)
    simulate.write_run(out, cfg, simulate.run(cfg).result, source="train-all")
    return out


def train_for_plant(params_file: str | Path, out: str | Path, *,
                    restarts: int | None = None, names: tuple[str, ...] | None = None
                    ) -> list[Path]:
    """Make every estimator (or ``names``) for the plant of ``params_file`` into ``out``."""
    params = Path(params_file)
    load_yaml_mapping(params, "parameter file")  # one line for a bad file, before any work
    d = Path(out)
    if d.exists() and any(d.iterdir()):
        raise ConfigError(f"output folder '{d}' is not empty (expected a new or empty "
                          "folder for the model set)")
    d.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    obs = observer_settings(params)
    for name in OBSERVERS:
        if names is None or name in names:
            path = d / f"{name}.yaml"
            # JSON is YAML too: the observers read these files as their YAML settings.
            path.write_text(f"# model of {name} for the plant of {params}\n"
                            + json.dumps(obs, indent=1) + "\n")
            written.append(path)
    chosen = [r for r in recipes(PRESET) if names is None or r.name in names]
    if not chosen:
        return written
    bags = d / "bags"
    bags.mkdir(exist_ok=True)
    train_bag = _simulate("training", params, bags / "training")
    test_bag = _simulate("testing", params, bags / "testing")
    runs = load_runs([train_bag])
    test_run = load_runs([test_bag])[0]
    made: dict[tuple[str, str], NeuralModel] = {}
    for recipe in chosen:
        for target in ("w2", "ms"):
            if recipe.prune_from:
                if (recipe.prune_from, target) not in made:
                    continue
                model = prune_one(made[(recipe.prune_from, target)], runs, PruneConfig(),
                                  echo=True)
            else:
                model = train_one(runs, recipe.config(target, restarts))
            model.training["preset"] = PRESET
            model.training["name"] = recipe.name
            model.training["plant_file"] = str(params)
            model.metrics["test"] = {**_test_metrics(model, test_run),
                                     "bag": "testing scenario, same plant"}
            made[(recipe.name, target)] = model
            path = d / f"{recipe.name}_{target}.json"
            modelfile.save(model, path)
            written.append(path)
            t = model.metrics["test"]
            print(f"{recipe.name:9s} {target}: {model.connections:2d} connections, testing "
                  f"eq. 12 {t['eq12_percent']:.4f} %, max {t['max_abs']:.4f} p.u. -> {path}",
                  file=sys.stderr, flush=True)
    return written
