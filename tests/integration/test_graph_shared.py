"""Nodes sharing one process (graph ``fast``): the same samples as the simulator."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import run_cli
from tests.integration.samples import assert_same_samples
from twomass_bags.bagio import read_run, sample_table

SHORT = """\
name: short
duration: 0.3
w_ref: {interp: step, points: [[0.0, 0.0], [0.02, 0.3]]}
mL: {interp: step, points: [[0.0, 0.0], [0.15, 0.2]]}
"""


def _estimators() -> list[str]:
    """Estimators that need no trained model file; the first one is fed back."""
    from twomass_estimators import registry

    return [e for e in ("kalman", "luenberger") if e in registry.available()]


def test_fast_graph_equals_offline_simulation(ros_env: dict[str, str],
                                              tmp_path: Path) -> None:
    """``--graph fast`` (plant, reference, controller and the fed-back estimator in one
    process, the other estimator in its own) records every column as ``simulate``."""
    scen = tmp_path / "short.yaml"
    scen.write_text(SHORT)
    ests = _estimators()
    run = ["--scenario", str(scen), "--plant", "rig", "--set", "plant.seed=7"]
    if ests:
        run += ["--feedback", ests[0], "--estimators", ",".join(ests)]
    graph_bag, sim_bag = tmp_path / "graph.bag", tmp_path / "sim.bag"
    proc = run_cli("launch", "--graph", "fast", *run, "--record", str(graph_bag),
                   env=ros_env, timeout=120, check=True)
    run_cli("simulate", *run, "--out", str(sim_bag), env=ros_env, check=True)

    shared = [ln for ln in proc.stdout.splitlines() if "(process loop," in ln]
    assert len(shared) == 1, proc.stdout
    for fqn in ("/plant", "/reference", "/controller", *(f"/estimator_{e}" for e in ests[:1])):
        assert fqn in shared[0], shared[0]
    for other in ests[1:]:  # not on the critical path: its own process
        assert f"/estimator_{other}" not in shared[0]
        assert f"started /estimator_{other} (twomass-estimator" in proc.stdout

    g, s = read_run(graph_bag), read_run(sim_bag)
    assert g.info["graph"] == "fast"
    tg, ts = sample_table(g), sample_table(s)
    assert_same_samples(tg, ts)
    assert abs(ts["w2"][-1] - 0.3) < 0.1
