"""``twomass demo`` ends in a picture, from any folder; errors a new user meets say what to do."""

from __future__ import annotations

import subprocess
from pathlib import Path

from tests.conftest import BIN, REPO, run_cli

PNG = b"\x89PNG\r\n\x1a\n"
REFERENCE_BAG = REPO / "bags" / "testing_rig.bag"


def test_demo_writes_a_png_beside_its_bag(tmp_path: Path) -> None:
    """Run outside the checkout: the bag and BAG.png land in --out, and the path is printed."""
    work = tmp_path / "elsewhere"
    work.mkdir()
    proc = subprocess.run([str(BIN / "twomass"), "demo", "--offline", "--out", "runs"],
                          cwd=work, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    bags = [p for p in (work / "runs").iterdir() if p.is_dir()]
    assert len(bags) == 1
    png = bags[0].with_name(bags[0].name + ".png")
    assert png.read_bytes().startswith(PNG)
    assert str(png.resolve()) in proc.stdout
    assert "nn_ff_opt" in proc.stdout and "kalman" in proc.stdout


def test_an_existing_output_bag_says_what_to_do(tmp_path: Path) -> None:
    """simulate --out onto a bag that exists: one line, exit 2, another --out or delete it."""
    bag = tmp_path / "run1"
    run_cli("simulate", "--scenario", "step", "--out", str(bag), check=True)
    proc = run_cli("simulate", "--scenario", "step", "--out", str(bag))
    assert proc.returncode == 2
    line = proc.stderr.strip()
    assert "\n" not in line and "already exists" in line
    assert "choose another output name or delete that bag" in line


def test_a_missing_model_file_says_where_the_shipped_ones_are(tmp_path: Path) -> None:
    """A model file that is not there: named, with the shipped folder and how to make one."""
    proc = run_cli("evaluate", "--bag", str(REFERENCE_BAG), "--out", str(tmp_path / "e"),
                   "--estimators", "nn_ff", "--model",
                   f"nn_ff={tmp_path / 'no_w2.json'},{tmp_path / 'no_ms.json'}")
    assert proc.returncode == 2
    line = proc.stderr.strip()
    assert "\n" not in line and "no_w2.json' does not exist" in line
    assert "twomass train-all" in line and "`twomass train`" in line and "models" in line
