"""train-all's tasks: the same model-file bytes in this process and on two Dask workers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from twomass_estimators.neural import modelfile
from twomass_estimators.neural.dataset import load_runs
from twomass_estimators.neural.shipped import recipes
from twomass_sim import simulate
from twomass_sim.cluster import Engine, Task
from twomass_sim.runconfig import resolve
from twomass_sim.trainall import make_network, without_clock


def _bag(out: Path, scenario: str, duration: float) -> Path:
    cfg = resolve(scenario=scenario, plant="rig", feedback="true")
    cfg = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario,
                                                                duration=duration))
    simulate.write_run(out, cfg, simulate.run(cfg).result)
    return out


@pytest.mark.timeout(600)
def test_networks_are_the_same_bytes_on_one_process_and_two_workers(tmp_path: Path) -> None:
    """Three short trainings of the rig set (FF, CF, linear): saved as train-all saves them,
    the files from a two-worker cluster equal those made in process; no wall-clock left."""
    runs = load_runs([_bag(tmp_path / "training", "training", 4.0)])
    test_run = load_runs([_bag(tmp_path / "testing", "testing", 2.0)])[0]
    todo = [(r, t) for r in recipes("rig") if not r.prune_from
            for t in ("w2", "ms")][:3]
    tasks = []
    for r, t in todo:
        cfg = r.config(t, restarts=1)
        cfg = dataclasses.replace(cfg, lm=dataclasses.replace(cfg.lm, epochs=15))
        tasks.append(Task(f"{r.name} {t}", make_network,
                          ("rig", r.name, cfg, runs, test_run, 1, True)))
    files: dict[int, list[bytes]] = {}
    for workers in (1, 2):
        with Engine(workers=workers) as eng:
            models = eng.run(tasks, "train")
        files[workers] = []
        for i, m in enumerate(models):
            p = tmp_path / f"w{workers}" / f"{i}.json"
            modelfile.save(without_clock(m), p)
            files[workers].append(p.read_bytes())
    assert files[1] == files[2]
    assert all(b'"seconds"' not in b for b in files[1])
