"""train-all's tasks: the same model-file bytes in this process and on two Dask workers."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from twomass_estimators.neural import modelfile
from twomass_estimators.neural.dataset import load_runs
from twomass_estimators.neural.modelfile import NeuralModel
from twomass_estimators.neural.shipped import recipes
from twomass_estimators.neural.train import train
from twomass_sim import simulate
from twomass_sim.cluster import Engine, Task
from twomass_sim.runconfig import resolve
from twomass_sim.trainall import _finish, network_tasks, without_clock


def _in_one_loop(name: str, cfg: Any, runs: Any, test_run: Any) -> NeuralModel:
    """A network as ``twomass train`` makes it, every restart in one loop."""
    return _finish(train(runs, cfg), "rig", name, test_run)


def _bag(out: Path, scenario: str, duration: float) -> Path:
    cfg = resolve(scenario=scenario, plant="rig", feedback="true")
    cfg = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario,
                                                                duration=duration))
    simulate.write_run(out, cfg, simulate.run(cfg).result)
    return out


@pytest.mark.timeout(600)
def test_networks_are_the_same_bytes_on_one_process_and_two_workers(tmp_path: Path) -> None:
    """Three short trainings of the rig set (FF, CF, linear): saved as train-all saves them,
    the files from a two-worker cluster, each restart a task of its own, equal those
    trained in one loop in process; no wall-clock left."""
    runs = load_runs([_bag(tmp_path / "training", "training", 4.0)])
    test_run = load_runs([_bag(tmp_path / "testing", "testing", 2.0)])[0]
    trained = [(r, t) for r in recipes("rig") if not r.prune_from for t in ("w2", "ms")]
    todo = [*trained[:3], (recipes("rig")[2], "w2")]
    assert todo[-1][0].cfg.arch == "linear"
    whole: list[Task] = []
    split: list[Task] = []
    models: list[int] = []
    for r, t in todo:
        cfg = r.config(t, restarts=2)
        cfg = dataclasses.replace(cfg, lm=dataclasses.replace(cfg.lm, epochs=15))
        whole.append(Task(f"{r.name} {t}", _in_one_loop, (r.name, cfg, runs, test_run)))
        split += network_tasks(f"{r.name} {t}", cfg, runs, 1, _finish,
                               ("rig", r.name, test_run), len(split))
        models.append(len(split) - 1)
    assert len(split) == 3 * (1 + 2 + 1) + 2  # data, restarts, assembly; linear: none
    with Engine() as eng:
        here = eng.run(whole, "train")
    with Engine(workers=2) as eng:
        results = eng.run(split, "train")
    files: dict[str, list[bytes]] = {}
    for key, made in (("here", here), ("split", [results[i] for i in models])):
        files[key] = []
        for i, m in enumerate(made):
            p = tmp_path / key / f"{i}.json"
            modelfile.save(without_clock(m), p)
            files[key].append(p.read_bytes())
    assert files["here"] == files["split"]
    assert all(b'"seconds"' not in b for b in files["here"])
