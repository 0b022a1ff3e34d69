"""``twomass train-all --presets rig_plus``: the nn_plus networks, on random profiles.

``PLUS_RUNS`` training runs on the rig with true feedback, each on its own random
profile (``twomass_common.profiles.draw`` of seed ``PLUS_SEED + i`` under
``PLUS_PROFILES``, written into the work folder as a scenario file) and its own plant
(``plus_plants``: every other one nominal, the others randomised as the robust set's).
Every simulation and every network is a task of the engine (``--workers``). The test
figures kept in the model files are of ``testing`` on the nominal rig and with T2
halved and doubled; the held-out suite is never simulated here.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from twomass_common.files import write_text
from twomass_common.profiles import draw
from twomass_estimators.neural.dataset import load_runs
from twomass_estimators.neural.modelfile import NeuralModel
from twomass_estimators.neural.register import MODELS_DIR
from twomass_estimators.neural.shipped import (
    PLUS,
    PLUS_PROFILES,
    PLUS_RUNS,
    PLUS_SEED,
    plus_plants,
    plus_recipes,
)
from twomass_sim.cluster import Engine, Task
from twomass_sim.trainall import (
    _test_metrics,
    robust_assignments,
    run_networks,
    save_randomised_set,
    simulate_bag,
)

__all__ = ["finish_plus", "plus_profile_file", "train_plus"]


def plus_profile_file(i: int, work: Path) -> Path:
    """Write the random profile of training run ``i`` into ``work``; returns its path."""
    scen = draw(PLUS_SEED + i, PLUS_PROFILES).scenario
    path = work / f"profile_{PLUS}_{i}.yaml"
    work.mkdir(parents=True, exist_ok=True)
    # JSON is YAML: the scenario loader reads it, and the values round-trip exactly.
    write_text(path, json.dumps(scen.to_dict(), indent=1) + "\n", "profile file", force=True)
    return path


def train_plus(*, work: Path, models: Path | None = None, restarts: int | None = None,
               runs: int = PLUS_RUNS, targets: tuple[str, ...] = ("w2", "ms"),
               engine: Engine | None = None, threads: int = 1) -> None:
    """Make the ``rig_plus`` set (``targets`` of it) into ``models/rig_plus/``."""
    root = models or MODELS_DIR
    engine = engine or Engine()
    plants = plus_plants(runs)
    sims = []
    for i, factors in enumerate(plants):
        sims.append(Task(f"{PLUS} training run {i}", simulate_bag,
                         (str(plus_profile_file(i, work)), "rig",
                          work / f"training_{PLUS}_{i}",
                          robust_assignments(factors, seed=100 + i))))
    tests: dict[str, tuple[str, list[str]]] = {"1": ("testing", [])}
    for f in ("0.5", "2"):
        tests[f] = ("testing", robust_assignments({"T2": float(f)}, seed=0))
    for f, (scen, assign) in tests.items():
        sims.append(Task(f"{PLUS} testing T2 x{f}", simulate_bag,
                         (scen, "rig", work / f"testing_{PLUS}_{f}", assign)))
    bags = engine.run(sims, f"simulate {PLUS}")
    data = load_runs(bags[:runs])
    test_runs = {f: load_runs([b])[0] for f, b in zip(tests, bags[runs:], strict=True)}
    for i, factors in enumerate(plants):
        drawn = ", ".join(f"{k} x{v:.3f}" for k, v in factors.items() if v != 1.0)
        print(f"{PLUS} training run {i}: profile seed {PLUS_SEED + i}, "
              f"{drawn or 'nominal rig'}", flush=True)
    mine = [(r, t) for r in plus_recipes() for t in targets]
    jobs = [(f"{PLUS} {r.name} {t}", r.config(t, restarts), (r.name, test_runs, plants))
            for r, t in mine]
    save_randomised_set(root / PLUS, mine, run_networks(
        engine, f"train {PLUS}", data, threads, finish_plus, jobs))


def finish_plus(model: NeuralModel, name: str, test_runs: dict[str, Any],
                plants: Any) -> NeuralModel:
    """A trained ``rig_plus`` network with its provenance and its three tests."""
    spec = dataclasses.asdict(PLUS_PROFILES)
    model.training["preset"] = "rig"
    model.training["name"] = name
    model.training["set"] = PLUS
    model.training["profiles"] = {
        "generator": "twomass_common.profiles.draw", "spec": spec,
        "seeds": [PLUS_SEED + i for i in range(len(plants))]}
    model.training["randomised_plants"] = {
        "ranges": "factors of the rig preset's nominal values; even runs nominal, the "
                  "others drawn as the rig_robust set's", "runs": plants}
    model.metrics["test"] = {**_test_metrics(model, test_runs["1"]),
                             "bag": "testing scenario, nominal rig"}
    for f in ("0.5", "2"):
        model.metrics[f"test_T2x{f}"] = {**_test_metrics(model, test_runs[f]),
                                         "bag": f"testing scenario, rig, T2 x{f}"}
    return model
