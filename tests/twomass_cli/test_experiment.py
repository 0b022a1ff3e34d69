"""``twomass experiment fig8|fig10`` as a user runs it: files, their shape, graph = offline."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli
from twomass_bags.bagio import read_run, sample_table
from twomass_common import topics

KEYS = ["itae", "overshoot_percent", "settling_time_s", "torsion_rms", "eq12_w2", "eq12_ms"]


def metrics(out: Path) -> dict[str, dict[str, float | None]]:
    """The runs of DIR/metrics.json, read as strict JSON (NaN or Infinity would fail)."""
    def refuse(word: str) -> None:
        raise AssertionError(f"metrics.json holds {word}: not strict JSON")

    data = json.loads((out / "metrics.json").read_text(), parse_constant=refuse)
    assert list(data) == ["runs"]
    return data["runs"]


def assert_run(m: dict[str, float | None], *, estimator: bool) -> None:
    """One run's entry: exactly the six keys, finite numbers, eq. 12 only for estimators."""
    assert list(m) == KEYS
    for k in ("itae", "overshoot_percent", "torsion_rms"):
        assert isinstance(m[k], float) and math.isfinite(m[k]) and m[k] >= 0, k
    assert m["settling_time_s"] is None or m["settling_time_s"] >= 0
    if estimator:
        for k in ("eq12_w2", "eq12_ms"):
            assert isinstance(m[k], float) and 0 < m[k] < 5, (k, m[k])
    else:
        assert m["eq12_w2"] is None and m["eq12_ms"] is None


def test_fig8_writes_metrics_bags_table_and_plots(tmp_path: Path) -> None:
    """fig8 with two sources: keys are the sources, bags are simulate's, table and PNGs exist."""
    out = tmp_path / "fig8"
    proc = run_cli("experiment", "fig8", "--sources", "true,nn_ff_opt", "--duration", "0.6",
                   "--out", str(out), check=True)
    runs = metrics(out)
    assert list(runs) == ["true", "nn_ff_opt"]
    assert_run(runs["true"], estimator=False)
    assert_run(runs["nn_ff_opt"], estimator=True)
    for src in runs:
        run = read_run(out / "bags" / src)
        assert run.info["source"] == "simulate" and run.info["feedback"] == src
        assert run.info["scenario"]["name"] == "closed_loop"
        assert run.info["controller"]["w0"] == 40.0 and run.info["controller"]["xi"] == 0.7
        assert run.info["preset"] == "rig"
        assert len(run.topic(topics.STATE)) == 600
    assert read_run(out / "bags" / "nn_ff_opt").estimators == ["nn_ff_opt"]
    table = (out / "table.md").read_text()
    assert "| nn_ff_opt |" in table and "The paper, Fig. 8," in table
    for png in ("fig8_closed_loop.png", "fig8_closed_loop_sources.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "fig8 nn_ff_opt: ITAE" in proc.stdout


def test_fig10_keys_are_scenario_slash_source(tmp_path: Path) -> None:
    """fig10 runs rig_02 and rig_04 with w0 = 45, xi = 1; bags in a folder per scenario."""
    out = tmp_path / "fig10"
    run_cli("experiment", "fig10", "--sources", "none,kalman", "--duration", "0.5",
            "--plant", "clean", "--out", str(out), check=True)
    runs = metrics(out)
    assert list(runs) == ["rig_02/none", "rig_02/kalman", "rig_04/none", "rig_04/kalman"]
    for key, m in runs.items():
        assert_run(m, estimator=key.endswith("kalman"))
        run = read_run(out / "bags" / key)
        scen, src = key.split("/")
        assert run.info["scenario"]["name"] == scen and run.info["feedback"] == src
        assert run.info["controller"]["w0"] == 45.0 and run.info["controller"]["xi"] == 1.0
        assert run.info["preset"] == "clean"
    # A bigger reversal is a bigger error to integrate: the figures follow the runs.
    assert runs["rig_04/none"]["itae"] > runs["rig_02/none"]["itae"]  # type: ignore[operator]
    for png in ("fig10_rig_02.png", "fig10_rig_04_sources.png"):
        assert (out / png).exists()


@pytest.mark.parametrize(("args", "needle"), [
    (["fig9"], "unknown experiment 'fig9'"),
    (["fig8", "--sources", "true,oracle"], "unknown source 'oracle'"),
    (["fig8", "--sources", "true,true"], "a source is named twice"),
    (["fig8", "--plant", "lab"], "unknown plant preset 'lab'"),
    (["fig8", "--duration", "-1"], "--duration -1.0: expected a number of seconds > 0"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], needle: str) -> None:
    """Bad input: one line on stderr naming it, exit code 2, nothing written."""
    out = tmp_path / "exp"
    proc = run_cli("experiment", *args, "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert not out.exists()


def test_existing_results_are_never_overwritten(tmp_path: Path) -> None:
    """A non-empty output folder is refused and left as it was."""
    out = tmp_path / "exp"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    proc = run_cli("experiment", "fig8", "--sources", "true", "--duration", "0.2",
                   "--out", str(out))
    assert proc.returncode == 2 and "exists and is not empty" in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
    assert (out / "metrics.json").read_text() == "{}"


def test_graph_run_equals_the_offline_one_to_the_bit(ros_env: dict[str, str],
                                                     tmp_path: Path) -> None:
    """``--graph``: the lockstep node graph records the same samples as the simulator, so
    metrics.json is the same to the last bit."""
    args = ["experiment", "fig8", "--sources", "kalman", "--duration", "0.3"]
    g, o = tmp_path / "graph", tmp_path / "offline"
    run_cli(*args, "--graph", "--out", str(g), env=ros_env, timeout=180, check=True)
    run_cli(*args, "--out", str(o), env=ros_env, check=True)
    assert metrics(g) == metrics(o)
    assert (g / "metrics.json").read_bytes() == (o / "metrics.json").read_bytes()
    rg, ro = read_run(g / "bags" / "kalman"), read_run(o / "bags" / "kalman")
    assert rg.info["source"] == "launch" and ro.info["source"] == "simulate"
    tg, to = sample_table(rg), sample_table(ro)
    assert set(tg) == set(to)
    for col in to:
        if col != "feedback":
            np.testing.assert_array_equal(tg[col], to[col], err_msg=col)
    assert "node graph `default`" in (g / "table.md").read_text()
