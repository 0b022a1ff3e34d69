"""``twomass simulate`` and ``twomass bag export`` as a user runs them."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli
from twomass_bags.bagio import read_run, sample_table
from twomass_common import topics

EXPORT_COLUMNS = ["t", "w_ref", "mL", "w1", "w2", "ms", "me", "w1_meas", "w2_meas", "me_meas",
                  "me_ref", "feedback"]


@pytest.fixture(scope="module")
def step_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bag of the step scenario on the rig preset."""
    out = tmp_path_factory.mktemp("sim") / "step"
    run_cli("simulate", "--scenario", "step", "--plant", "rig", "--out", str(out), check=True)
    return out


def test_bag_holds_the_contract(step_bag: Path) -> None:
    """One message per sample on every sample topic, stamps contiguous from 0 at Ts."""
    run = read_run(step_bag)
    for topic in (topics.REFERENCE, topics.MEASUREMENT, topics.STATE, topics.COMMAND):
        s = run.topic(topic)
        assert len(s) == 1000
        assert np.array_equal(s.t_ns, np.arange(1000) * 1_000_000)
        assert run.types[topic] == topics.JOINT_STATE
    assert run.info["scenario"]["name"] == "step"
    assert run.info["preset"] == "rig" and run.info["feedback"] == "true"
    assert run.info["plant"]["Tc"] == 0.0026 and run.info["seed"] == 0
    assert set(run.topic(topics.COMMAND).frame_ids) == {"true"}


def test_export_has_the_columns(step_bag: Path, tmp_path: Path) -> None:
    """The CSV has one row per sample and the documented columns."""
    out = tmp_path / "run.csv"
    run_cli("bag", "export", str(step_bag), "--csv", str(out), check=True)
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == EXPORT_COLUMNS
    assert len(rows) == 1001
    table = sample_table(read_run(step_bag))
    assert float(rows[-1][4]) == table["w2"][-1]


def test_estimators_are_recorded_and_exported(tmp_path: Path) -> None:
    """Every estimator's estimates get their topic and <name>.w2, <name>.ms columns."""
    from twomass_estimators import registry

    names = registry.available()
    if not names:
        pytest.skip("no estimator registered yet")
    out = tmp_path / "est"
    run_cli("simulate", "--scenario", "step", "--plant", "clean", "--estimators", names[0],
            "--out", str(out), check=True)
    table = sample_table(read_run(out))
    assert f"{names[0]}.w2" in table and f"{names[0]}.ms" in table


@pytest.mark.parametrize(("args", "needle"), [
    (["--scenario", "nope"], "unknown scenario 'nope'"),
    (["--plant", "lab"], "unknown plant preset 'lab'"),
    (["--set", "plant.Tc=-0.001"], "'plant.Tc' = -0.001 s: expected > 0.0 s"),
    (["--set", "plant.bogus=1"], "unknown parameter 'plant.bogus'"),
    (["--set", "nosection=1"], "expected SECTION.NAME=VALUE"),
    (["--feedback", "oracle"], "unknown estimator 'oracle'"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], needle: str) -> None:
    """Bad input names the problem in one line on stderr; exit code 2; no bag left half made."""
    out = tmp_path / "bag"
    proc = run_cli("simulate", *args, "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert not out.exists()


@pytest.mark.parametrize(("text", "needle"), [
    ("duration: [1\n", "malformed YAML at line"),
    ("- just a list\n", "expected a YAML mapping"),
    ("duration: 1.0\nw_ref: {points: [[0, 0.1]]}\nspeed: 3\n", "unknown key 'speed'"),
    ("duration: -1\nw_ref: {points: [[0, 0.1]]}\n", "duration = -1: expected > 0 s"),
    ("duration: 1\nw_ref: {interp: cubic, points: [[0, 0.1]]}\n", "w_ref.interp = 'cubic'"),
])
def test_bad_scenario_file(tmp_path: Path, text: str, needle: str) -> None:
    """A malformed or wrong scenario file is one line naming it, exit 2."""
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    proc = run_cli("simulate", "--scenario", str(f), "--out", str(tmp_path / "bag"))
    assert proc.returncode == 2
    assert needle in proc.stderr and str(f) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_params_file_and_set_override(tmp_path: Path) -> None:
    """A YAML parameter file and --set reach the run record; --set wins."""
    f = tmp_path / "p.yaml"
    f.write_text("plant: {eps: 0.04, seed: 7}\ncontroller: {w0: 35}\n")
    out = tmp_path / "bag"
    run_cli("simulate", "--scenario", "step", "--params", str(f), "--set", "plant.seed=9",
            "--out", str(out), check=True)
    info = read_run(out).info
    assert info["plant"]["eps"] == 0.04 and info["plant"]["seed"] == 9
    assert info["controller"]["w0"] == 35.0


def test_existing_output_is_not_overwritten(step_bag: Path) -> None:
    """An existing bag is never overwritten."""
    proc = run_cli("simulate", "--scenario", "step", "--out", str(step_bag))
    assert proc.returncode == 2 and "already exists" in proc.stderr
    assert len(read_run(step_bag).topic(topics.STATE)) == 1000


@pytest.mark.pinned
def test_repeat_from_the_bag_alone(tmp_path: Path) -> None:
    """--repeat BAG reruns a recorded run from its run_info: the same samples."""
    a, b = tmp_path / "a", tmp_path / "b"
    run_cli("simulate", "--scenario", "step", "--set", "plant.seed=5", "--set",
            "controller.w0=35", "--out", str(a), check=True)
    run_cli("simulate", "--repeat", str(a), "--out", str(b), check=True)
    ta, tb = sample_table(read_run(a)), sample_table(read_run(b))
    for key in EXPORT_COLUMNS[:-1]:
        assert np.array_equal(ta[key], tb[key]), key
    assert read_run(b).info["controller"]["w0"] == 35.0
