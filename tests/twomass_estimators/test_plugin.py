"""An estimator plug-in, pip-installed into a temporary folder, works everywhere by name.

The example package ``examples/twomass_reduced_observer`` is installed with
``pip install --no-deps --target TMP`` (the shared venv is not touched) and every
process that should see it gets ``PYTHONPATH=TMP``: importlib.metadata then finds its
entry point in TMP's ``.dist-info``, exactly as for a package installed into the venv.
The example's own tests (its math, eq. 12, the closed loop) are in
``examples/twomass_reduced_observer/tests``, collected with the project's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO, run_cli
from twomass_bags.bagio import read_run, sample_table
from twomass_estimators import registry

EXAMPLE = REPO / "examples" / "twomass_reduced_observer"
NAME = "reduced_observer"
BIN = Path(sys.executable).parent

# Replays a bag's measurements through the installed plug-in; prints the largest
# difference from the estimate the bag recorded.
_REPLAY = """
import sys, numpy as np
from twomass_bags.bagio import read_run, sample_table
from twomass_estimators import registry
from twomass_estimators.base import run_open_loop
cols = sample_table(read_run(sys.argv[1]))
est = registry.create("reduced_observer", preset=sys.argv[2])
w2, ms = run_open_loop(est, cols["w1_meas"], cols["me_meas"])
print(max(np.max(np.abs(w2 - cols["reduced_observer.w2"])),
          np.max(np.abs(ms - cols["reduced_observer.ms"]))))
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with the example pip-installed into it (built from a copy of its source)."""
    src = tmp_path_factory.mktemp("plugin-src") / "pkg"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns(
        "build", "*.egg-info", "__pycache__", ".pytest_cache", "tests"))
    target = tmp_path_factory.mktemp("plugin-site")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--disable-pip-version-check",
                    "--no-deps", "--no-build-isolation", "--no-index", "--target", str(target),
                    str(src)], check=True, capture_output=True, text=True, timeout=300)
    return target


def with_site(env: dict[str, str], site: Path) -> dict[str, str]:
    """``env`` with the plug-in's folder first on PYTHONPATH."""
    out = dict(env)
    out["PYTHONPATH"] = os.pathsep.join([str(site), *filter(None, [env.get("PYTHONPATH")])])
    out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return out


def test_registry_lists_the_installed_plugin_and_its_config(site: Path) -> None:
    """In a process that sees TMP the name is available, from its entry point, with a config."""
    code = ("import dataclasses, json; from twomass_estimators import registry; "
            "cfg = registry.config_of('reduced_observer', preset='rig'); "
            "print(json.dumps([registry.available(), registry.origin('reduced_observer'), "
            "[f.name for f in dataclasses.fields(cfg)]]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=with_site(dict(os.environ), site), timeout=120, check=True)
    names, origin, fields = json.loads(proc.stdout)
    assert NAME in names and {"kalman", "luenberger"} <= set(names)
    assert origin == "twomass_reduced_observer.register:REDUCED_OBSERVER"
    assert {"p1", "p2", "p3", "T1", "Tc", "Ts"} <= set(fields)
    # This process never had TMP on its path: the venv itself did not change.
    assert NAME not in registry.available()


def test_simulate_evaluate_and_bench_take_the_plugin(site: Path, tmp_path: Path) -> None:
    """``simulate --estimators``, ``evaluate --estimators`` and ``bench estimators`` by name."""
    env = with_site(dict(os.environ), site)
    bag = tmp_path / "run"
    run_cli("simulate", "--scenario", "step", "--plant", "clean", "--estimators",
            f"{NAME},kalman", "--out", str(bag), env=env, check=True)
    assert read_run(bag).estimators == ["kalman", NAME]
    run_cli("evaluate", "--bag", str(bag), "--estimators", f"{NAME},kalman", "--out",
            str(tmp_path / "eval"), "--no-plots", env=env, check=True)
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())["estimators"]
    assert metrics[NAME]["ms"]["eq12_percent"] < 0.05  # clean: w1 is exact
    run_cli("bench", "estimators", "--estimators", NAME, "--samples", "200", "--repeats",
            "1", "--json", str(tmp_path / "bench.json"), env=env, check=True)
    assert "us_per_sample" in json.loads((tmp_path / "bench.json").read_text())[NAME]
    # Without TMP the name is unknown: one line, exit 2.
    bad = run_cli("simulate", "--scenario", "step", "--estimators", NAME, "--out",
                  str(tmp_path / "no"), env=dict(os.environ))
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and f"unknown estimator '{NAME}'" in bad.stderr


@pytest.mark.parametrize("value, says", [
    ("5.0", "Max: 0.0"),  # the range of the field's param() metadata, in its descriptor
    ("0.0", f"'{NAME}.p1' = 0.0 1/s: expected < 0"),  # the config's own check
])
def test_node_declares_the_plugins_config_as_parameters(site: Path, ros_env: dict[str, str],
                                                        value: str, says: str) -> None:
    """``twomass-estimator -p estimator:=reduced_observer -p p1:=V``: checked, one line, exit 2."""
    proc = subprocess.run([str(BIN / "twomass-estimator"), "--ros-args", "-p",
                           f"estimator:={NAME}", "-p", f"p1:={value}"], capture_output=True,
                          text=True, env=with_site(ros_env, site), timeout=120, check=False)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    # The node may log a refused configuration first; its exit line names the field.
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("twomass-estimator: error: ") and "p1" in last and says in last


def test_launch_runs_the_plugin_node_and_feeds_it_back(site: Path, ros_env: dict[str, str],
                                                       tmp_path: Path) -> None:
    """The graph's estimate topic equals offline replay, and the controller feeds it back."""
    env = with_site(ros_env, site)
    bag = tmp_path / "graph"
    run_cli("launch", "--scenario", "step", "--estimators", NAME, "--feedback", NAME,
            "--record", str(bag), env=env, timeout=180, check=True)
    run = read_run(bag)
    assert run.counts[f"/twomass/estimate/{NAME}"] == 1000
    cols = sample_table(run)
    assert set(cols["feedback"]) == {NAME}
    proc = subprocess.run([sys.executable, "-c", _REPLAY, str(bag), "rig"],
                          capture_output=True, text=True, env=env, timeout=120, check=True)
    assert float(proc.stdout) == 0.0  # lockstep: the node steps on exactly these samples
