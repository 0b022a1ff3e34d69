"""docs/identification.md, run as written: measured file -> plant -> estimators -> loop.

The file is a short run of a test rig that is not the project's kernel; training is
cut to the linear network and the Kalman filter, one restart, to keep the test short.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import yaml

from tests.conftest import REPO, run_cli
from tests.twomass_sim.rigmodel import PLANTS, record, write_csv

DOC = REPO / "docs" / "identification.md"
QUICK = {"train-all": ["--only", "linear,kalman", "--restarts", "1"]}


def commands() -> list[list[str]]:
    """Every ``twomass`` command of the page's sh blocks, in order."""
    blocks = re.findall(r"```sh\n(.*?)```", DOC.read_text(), flags=re.S)
    out = []
    for block in blocks:
        for line in block.splitlines():
            for part in line.split("&&"):
                argv = shlex.split(part)
                if argv and argv[0] == "twomass":
                    out.append(argv[1:])
    return out


def test_walkthrough_runs(tmp_path: Path) -> None:
    """Each command of the page succeeds; the plant file and the model set are used."""
    p = PLANTS[1]
    write_csv(str(tmp_path / "lab.csv"), record(p, 4.0), p)
    cmds = commands()
    assert [c[0] for c in cmds] == ["simulate", "bag", "bag", "identify", "simulate",
                                    "train-all", "simulate", "evaluate"]
    import os

    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        for argv in cmds:
            argv = [("linear" if a == "nn_ff" else a.replace("nn_ff,", "linear,"))
                    for a in argv] + QUICK.get(argv[0], [])
            proc = run_cli(*argv, timeout=600)
            assert proc.returncode == 0, (argv, proc.stdout, proc.stderr)
    finally:
        os.chdir(here)
    plant = yaml.safe_load((tmp_path / "lab_plant.yaml").read_text())["plant"]
    assert abs(plant["T2"] - p.T2) <= 0.03 * p.T2
    assert (tmp_path / "lab_models" / "linear_w2.json").exists()
    assert (tmp_path / "lab_models" / "kalman.yaml").exists()
    assert (tmp_path / "lab_report" / "bode.png").exists()
    assert (tmp_path / "lab_eval" / "metrics.json").exists()
