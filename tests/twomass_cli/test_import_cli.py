"""``twomass bag import`` as a user runs it, and the bag tools on an imported run."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli
from tests.twomass_bags.test_importer import signals, write_csv
from twomass_cli.main import main


@pytest.fixture(scope="module")
def imported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A CSV run with speeds in rpm imported into a bag."""
    d = tmp_path_factory.mktemp("imp")
    src = write_csv(d / "lab.csv", signals())
    proc = run_cli("bag", "import", str(src), "--out", str(d / "lab"), "--units", "rpm",
                   "--w-nominal", "1450", check=True)
    assert "500 samples at Ts = 1 ms" in proc.stdout
    return d / "lab"


def test_info_and_export(imported: Path, tmp_path: Path) -> None:
    """``bag info`` lists the imported topics; ``bag export`` writes one row per sample."""
    info = json.loads(run_cli("bag", "info", str(imported), "--json", check=True).stdout)
    counts = {t["name"]: t["count"] for t in info["topics"]}
    assert counts["/twomass/measurement"] == 500 and counts["/twomass/load"] == 500
    run_cli("bag", "export", str(imported), "--csv", str(tmp_path / "out.csv"), check=True)
    with (tmp_path / "out.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 500 and rows[0]["ms"] == "" and rows[0]["feedback"] == "import"
    assert np.isclose(float(rows[10]["w1"]), 0.5 * np.sin(5 * 0.01))


def test_evaluate_scores_w2_only(imported: Path, tmp_path: Path) -> None:
    """``evaluate`` scores w2 against the load encoder; ms has no true value (null)."""
    proc = run_cli("evaluate", "--bag", str(imported), "--out", str(tmp_path / "ev"),
                   "--estimators", "kalman", "--no-plots", check=True)
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())["estimators"]["kalman"]
    assert m["ms"] is None and m["w2"]["eq12_percent"] >= 0
    assert "kalman" in proc.stdout


def test_bad_input_is_one_line_exit_2(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    """Bad input: one line on stderr, exit code 2, no bag (in process: start-up is slow)."""
    s = signals()
    s["w1"][3] = np.inf
    src = write_csv(tmp_path / "bad.csv", s)
    for extra, text in ((["--units", "rpm", "--w-nominal", "1450"], "column 'w1': inf"),
                        (["--units", "furlong"], "unknown unit"),
                        (["--units", "rpm"], "expected --w-nominal"),
                        (["--map", "w9=x"], "unknown signal")):
        code = main(["bag", "import", str(src), "--out", str(tmp_path / "b"), *extra])
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.count("\n") == 1 and text in err
        assert not (tmp_path / "b").exists()


def test_train_where_the_target_exists(imported: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """``train`` takes w2 from the load encoder; ms, which no file holds, is refused."""
    common = ["train", "--bag", str(imported), "--val-bag", str(imported), "--arch",
              "linear", "--epochs", "5"]
    assert main([*common, "--target", "w2", "--out", str(tmp_path / "w2.json")]) == 0
    capsys.readouterr()
    assert main([*common, "--target", "ms", "--out", str(tmp_path / "ms.json")]) == 2
    err = capsys.readouterr().err
    assert "no true value of ms" in err and err.count("\n") == 1
