"""``twomass train-all``: simulate the training and testing runs, remake every shipped model.

For each measurement preset: the ``training`` scenario (feedback from the true state,
as the paper's Fig. 1) is simulated into a bag, every recipe of ``shipped`` is trained
(and ``nn_ff_opt`` pruned from ``nn_ff``) on it, and the ``testing`` scenario, never used
for training or selection, gives the test metrics kept in each model file.

The set ``rig_robust`` (``--presets rig_robust``) is made from several ``training`` runs
on the rig with randomised plant parameters (``shipped.robust_plants``, seeded); its
networks are tested on ``testing`` of the nominal rig like the others, and on the same
scenario with T2 halved and doubled. The set ``rig_plus`` (``--presets rig_plus``) is
made from random profiles by ``trainplus``, which uses the helpers here.
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from twomass_common.errors import ConfigError
from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural import modelfile
from twomass_estimators.neural.dataset import RunArrays, load_runs
from twomass_estimators.neural.modelfile import NeuralModel
from twomass_estimators.neural.progress import prune_one
from twomass_estimators.neural.prune import PruneConfig
from twomass_estimators.neural.register import MODELS_DIR
from twomass_estimators.neural.shipped import (
    PLUS,
    PRESETS,
    ROBUST,
    ROBUST_RUNS,
    ROBUST_SEED,
    recipes,
    robust_plants,
    robust_recipes,
)
from twomass_estimators.neural.threads import set_threads
from twomass_estimators.neural.train import (
    Prepared,
    assemble,
    prepare,
    restart,
    restarts_of,
)
from twomass_sim import simulate
from twomass_sim.cluster import After, Engine, Task
from twomass_sim.runconfig import resolve

__all__ = ["assemble_network", "finish_robust", "network_tasks", "prune_network",
           "restart_network", "robust_assignments", "run_networks",
           "save_randomised_set", "simulate_bag", "train_all", "train_robust",
           "without_clock"]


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


def _test_metrics(model: NeuralModel, test_run: RunArrays) -> dict[str, float]:
    X = model.design.features(test_run.w1, test_run.me)
    return eq12(test_run.target(model.target), model.predict(X))


def restart_network(prep: Prepared, r: int, threads: int) -> Any:
    """One restart of a network as one task."""
    set_threads(threads)
    return restart(prep, r)


def assemble_network(finish: Callable[..., NeuralModel], finish_args: tuple[Any, ...],
                     threads: int, prep: Prepared, *results: Any) -> NeuralModel:
    """A network from its restarts' results as one task, with ``finish(model,
    *finish_args)``'s test metrics and provenance."""
    set_threads(threads)
    return finish(assemble(prep, results), *finish_args)


def network_tasks(name: str, cfg: Any, runs: Any, threads: int,
                  finish: Callable[..., NeuralModel], finish_args: tuple[Any, ...],
                  first: int) -> list[Task]:
    """The tasks that train one network, the first at index ``first`` of its run.

    One task prepares the data, one per restart trains (the restarts of one network
    run side by side: the largest network is a third of a set's training), and the
    last picks the best and finishes it; its result is the model. The model is the
    same bytes as ``train`` makes in one loop.
    """
    prep = Task(f"{name} data", prepare, (runs, cfg))
    n = restarts_of(cfg)
    tasks = [prep] + [Task(f"{name} restart {r}", restart_network, (After(first), r, threads))
                      for r in range(n)]
    tasks.append(Task(name, assemble_network,
                      (finish, finish_args, threads, After(first),
                       *(After(first + 1 + r) for r in range(n)))))
    return tasks


def run_networks(engine: Engine, label: str, runs: Any, threads: int,
                 finish: Callable[..., NeuralModel],
                 jobs: Sequence[tuple[str, Any, tuple[Any, ...]]]) -> list[NeuralModel]:
    """Train each ``(name, cfg, finish_args)`` of ``jobs`` on ``runs`` in one batch of
    ``engine`` (``network_tasks``); the models in the order of ``jobs``."""
    tasks: list[Task] = []
    at = []
    for name, cfg, finish_args in jobs:
        tasks += network_tasks(name, cfg, runs, threads, finish, finish_args, len(tasks))
        at.append(len(tasks) - 1)
    results = engine.run(tasks, label)
    return [results[i] for i in at]


def prune_network(preset: str, name: str, model: NeuralModel, runs: Any, test_run: Any,
                  threads: int, quiet: bool) -> NeuralModel:
    """One pruned network as one task: pruned from ``model``, with its test metrics."""
    set_threads(threads)
    return _finish(prune_one(model, runs, PruneConfig(), echo=not quiet), preset, name,
                   test_run)


def without_clock(model: NeuralModel) -> NeuralModel:
    """``model`` without the wall-clock seconds of its training and pruning steps.

    They depend on the machine and its load, not on the inputs; without them a remade
    set is the same bytes wherever and on however many workers its tasks ran.
    """
    training = {k: v for k, v in model.training.items() if k != "seconds"}
    if isinstance(training.get("pruning"), dict):
        training["pruning"] = {k: v for k, v in training["pruning"].items()
                               if k != "seconds"}
    history = [{k: v for k, v in h.items() if k != "seconds"} for h in model.history]
    return dataclasses.replace(model, training=training, history=history)


def _finish(model: NeuralModel, preset: str, name: str, test_run: Any) -> NeuralModel:
    model.training["preset"] = preset
    model.training["name"] = name
    model.metrics["test"] = {**_test_metrics(model, test_run),
                             "bag": "testing scenario, same preset"}
    return model


def train_all(presets: list[str], *, work: Path, models: Path | None = None,
              restarts: int | None = None, engine: Engine | None = None,
              threads: int = 1) -> None:
    """Make the model set of every preset in ``presets`` into ``models/<preset>/``.

    Each restart of a network is a task of ``engine`` (default: in this process), with
    one task before it that prepares the data and one after that finishes the network
    (``network_tasks``); a network pruned from another is a task that starts as soon as
    that one is done.
    """
    for p in presets:
        if p not in (*PRESETS, ROBUST):
            why = f" ({PLUS} is made by trainplus.train_plus)" if p == PLUS else ""
            raise ConfigError(f"preset {p!r}: expected one of {', '.join(PRESETS)}, "
                              f"{ROBUST}{why}")
    root = models or MODELS_DIR
    engine = engine or Engine()
    engine.start()  # the workers come up while the bags are simulated
    quiet = not engine.in_process
    # Every preset's networks in one batch: a preset's long chain (its FF network, then
    # the pruning) runs beside the other presets' restarts, not after them.
    tasks: list[Task] = []
    made: dict[str, list[tuple[Any, str, int]]] = {}  # (recipe, target, index of its model)
    for preset in (p for p in presets if p != ROBUST):
        train_bag = simulate_bag("training", preset, work / f"training_{preset}")
        test_bag = simulate_bag("testing", preset, work / f"testing_{preset}")
        runs = load_runs([train_bag])
        test_run = load_runs([test_bag])[0]
        # Each trained network with the networks pruned from it right after: a pruning
        # then starts as soon as its own network is done, beside the others' restarts.
        ours = made.setdefault(preset, [])
        for trained in (r for r in recipes(preset) if not r.prune_from):
            for t in ("w2", "ms"):
                tasks += network_tasks(f"{preset} {trained.name} {t}",
                                       trained.config(t, restarts), runs, threads, _finish,
                                       (preset, trained.name, test_run), len(tasks))
                ours.append((trained, t, at := len(tasks) - 1))
                for r in recipes(preset):
                    if r.prune_from == trained.name:
                        tasks.append(Task(f"{preset} {r.name} {t}", prune_network,
                                          (preset, r.name, After(at), runs, test_run,
                                           threads, quiet)))
                        ours.append((r, t, len(tasks) - 1))
    results = engine.run(tasks, f"train {', '.join(made)}") if tasks else []
    for preset, ours in made.items():
        order = {r.name: i for i, r in enumerate(recipes(preset))}
        for recipe, target, i in sorted(ours, key=lambda m: (bool(m[0].prune_from),
                                                              order[m[0].name])):
            model = results[i]
            path = root / preset / f"{recipe.name}_{target}.json"
            modelfile.save(without_clock(model), path, force=True)  # remakes the set
            t = model.metrics["test"]
            print(f"{preset:5s} {recipe.name:9s} {target}: {model.connections:2d} "
                  f"connections, testing eq. 12 {t['eq12_percent']:.4f} %, max "
                  f"{t['max_abs']:.4f} p.u. -> {path}", flush=True)
    if ROBUST in presets:
        train_robust(work=work, models=root, restarts=restarts, engine=engine,
                     threads=threads)


def robust_assignments(factors: dict[str, float], seed: int) -> list[str]:
    """``--set`` lines of one randomised training plant: factors of the rig's values."""
    from twomass_plant.params import preset as plant_preset

    nominal = plant_preset("rig")
    return [f"plant.{name}={getattr(nominal, name) * f!r}" for name, f in factors.items()] \
        + [f"plant.seed={seed}"]


def train_robust(*, work: Path, models: Path | None = None, restarts: int | None = None,
                 runs: int = ROBUST_RUNS, seed: int = ROBUST_SEED,
                 names: tuple[str, ...] | None = None,
                 targets: tuple[str, ...] = ("w2", "ms"), engine: Engine | None = None,
                 threads: int = 1) -> None:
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
    test_runs = {k: load_runs([b])[0] for k, b in tests.items()}
    engine = engine or Engine()
    mine = [(r, t) for r in robust_recipes() if names is None or r.name in names
            for t in targets]
    jobs = [(f"{ROBUST} {r.name} {t}", r.config(t, restarts), (r.name, test_runs, plants, seed))
            for r, t in mine]
    save_randomised_set(root / ROBUST, mine, run_networks(
        engine, f"train {ROBUST}", data, threads, finish_robust, jobs))


def save_randomised_set(folder: Path, made: list[tuple[Any, str]],
                        models: list[NeuralModel]) -> None:
    """Save a randomised-plant set's networks (``made``: (recipe, target) of each) into
    ``folder`` and print their eq. 12 at T2 halved, nominal and doubled."""
    for (recipe, target), model in zip(made, models, strict=True):
        path = folder / f"{recipe.name}_{target}.json"
        modelfile.save(without_clock(model), path, force=True)  # remakes the set
        t = [model.metrics[k]["eq12_percent"] for k in ("test_T2x0.5", "test",
                                                        "test_T2x2")]
        print(f"{folder.name} {recipe.name} {target}: {model.connections} connections, "
              f"testing eq. 12 at T2 x0.5 / x1 / x2: {t[0]:.4f} / {t[1]:.4f} / "
              f"{t[2]:.4f} % -> {path}", flush=True)


def finish_robust(model: NeuralModel, name: str, test_runs: dict[str, Any], plants: Any,
                  seed: int) -> NeuralModel:
    """A trained ``rig_robust`` network with its provenance and its three tests."""
    model.training["preset"] = "rig"
    model.training["name"] = name
    model.training["set"] = ROBUST
    model.training["randomised_plants"] = {
        "ranges": "factors of the rig preset's nominal values; T2 and Tc "
                  "log-uniform, the others uniform, T2 stratified",
        "seed": seed, "runs": plants}
    model.metrics["test"] = {**_test_metrics(model, test_runs["1"]),
                             "bag": "testing scenario, nominal rig"}
    for f in ("0.5", "2"):
        model.metrics[f"test_T2x{f}"] = {**_test_metrics(model, test_runs[f]),
                                         "bag": f"testing scenario, rig, T2 x{f}"}
    return model
