"""``twomass identify`` as a user runs it (in process: start-up is slow here)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from twomass_cli.main import main


@pytest.fixture(scope="module")
def ident_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ident scenario simulated on the rig preset (the project's own plant)."""
    out = tmp_path_factory.mktemp("idcli") / "ident"
    assert main(["simulate", "--scenario", "ident", "--out", str(out)]) == 0
    return out


def test_json_and_plant_file(ident_bag: Path, tmp_path: Path,
                             capsys: pytest.CaptureFixture[str]) -> None:
    """--json gives values, intervals, resonances and fits; the file is a plant: section."""
    capsys.readouterr()
    out = tmp_path / "plant.yaml"
    assert main(["identify", "--bag", str(ident_bag), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["parameters"]) == {"T1", "T2", "Tc", "eps", "mf1_c", "mf1_v", "mf2_c",
                                      "mf2_v", "Tm"}
    assert abs(doc["parameters"]["Tc"]["value"] - 0.0026) < 0.03 * 0.0026
    assert doc["fit_percent"]["w1"] > 95 and doc["fit_percent"]["w2"] > 95
    assert 9.0 < doc["resonance_hz"] < 10.6 and doc["antiresonance_hz"] < doc["resonance_hz"]
    plant = yaml.safe_load(out.read_text())["plant"]
    assert plant["Ts"] == 0.001 and abs(plant["T1"] - 0.203) < 0.03 * 0.203
    # --params reads it
    assert main(["simulate", "--scenario", "step", "--params", str(out), "--out",
                 str(tmp_path / "check")]) == 0


def test_too_short_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A 1 s record: one line naming what is missing, exit 2, no plant file."""
    bag = tmp_path / "step"
    assert main(["simulate", "--scenario", "step", "--out", str(bag)]) == 0
    capsys.readouterr()
    code = main(["identify", "--bag", str(bag), "--out", str(tmp_path / "p.yaml")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "expected at least 2 s" in err
    assert not (tmp_path / "p.yaml").exists()


def test_an_existing_plant_file_is_refused_before_the_work(
        ident_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--out of an existing file: one line, exit 2, the file unchanged; --force replaces."""
    out = tmp_path / "plant.yaml"
    out.write_text("mine\n")
    capsys.readouterr()
    code = main(["identify", "--bag", str(ident_bag), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "already exists" in err
    assert out.read_text() == "mine\n"
    assert main(["identify", "--bag", str(ident_bag), "--out", str(out), "--force"]) == 0
    assert "plant" in yaml.safe_load(out.read_text())
