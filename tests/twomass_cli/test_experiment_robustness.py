"""``twomass experiment robustness``: a short sweep as a user runs it; its files and refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path

from tests.conftest import run_cli
from twomass_bags.bagio import read_run

KEYS = ["eq12_w2", "eq12_ms", "itae", "torsion_rms", "stable"]


def points(out: Path) -> dict[str, dict[str, dict[str, object]]]:
    """DIR/metrics.json read as strict JSON (NaN or Infinity would fail)."""
    def refuse(word: str) -> None:
        raise AssertionError(f"metrics.json holds {word}: not strict JSON")

    data = json.loads((out / "metrics.json").read_text(), parse_constant=refuse)
    assert list(data) == ["points"]
    return data["points"]


def test_two_point_sweep_writes_metrics_table_plot_and_bags(tmp_path: Path) -> None:
    """T2 x0.5 and x1: one entry per estimator with the five keys; the bags are simulate's."""
    out = tmp_path / "rob"
    ests = ["kalman", "kalman_adaptive", "nn_cf_robust"]
    proc = run_cli("experiment", "robustness", "--factors", "0.5,1", "--estimators",
                   ",".join(ests), "--duration", "0.5", "--out", str(out), check=True)
    pts = points(out)
    assert list(pts) == ["plant.T2=0.5", "plant.T2=1"]
    for key, by_est in pts.items():
        assert list(by_est) == ests
        for m in by_est.values():
            assert list(m) == KEYS
            for k in KEYS[:4]:
                assert isinstance(m[k], float) and math.isfinite(m[k]) and m[k] > 0, (key, k)
            # A 0.5 s run ends within the ramp, so the criterion may well fail: a bool.
            assert isinstance(m["stable"], bool)
        factor = float(key.split("=")[1])
        ol = read_run(out / "bags" / key / "open_loop")
        assert ol.info["scenario"]["name"] == "testing" and ol.info["feedback"] == "true"
        assert ol.info["plant"]["T2"] == 0.203 * factor and ol.info["preset"] == "rig"
        assert ol.estimators == ests
        for e in ests:
            cl = read_run(out / "bags" / key / e)
            assert cl.info["scenario"]["name"] == "closed_loop" and cl.info["feedback"] == e
            assert cl.info["plant"]["T2"] == 0.203 * factor
    # The changed plant moves the nominal Kalman filter's error, and the estimators differ.
    assert pts["plant.T2=0.5"]["kalman"]["eq12_w2"] != pts["plant.T2=1"]["kalman"]["eq12_w2"]
    table = (out / "table.md").read_text()
    assert "## plant.T2 (nominal 0.203)" in table and "| kalman_adaptive |" in table
    assert (out / "robustness_plant_T2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "robustness plant.T2=0.5 kalman:" in proc.stdout


def test_other_parameters_and_integer_ppr(tmp_path: Path) -> None:
    """Two --param in turn; ppr is scaled to an integer count."""
    out = tmp_path / "rob"
    run_cli("experiment", "robustness", "--param", "plant.ppr", "--param", "plant.Tc",
            "--factors", "0.5", "--estimators", "luenberger", "--duration", "0.3",
            "--out", str(out), check=True)
    assert list(points(out)) == ["plant.ppr=0.5", "plant.Tc=0.5"]
    info = read_run(out / "bags" / "plant.ppr=0.5" / "luenberger").info
    assert info["plant"]["ppr"] == 18000
    assert (out / "robustness_plant_ppr.png").exists()


def test_refusals_are_one_line_and_exit_2(tmp_path: Path) -> None:
    """A zero nominal value, an unknown parameter or factor: one line, exit 2, nothing run."""
    cases = [
        (["--plant", "clean", "--param", "plant.me_noise"], "nominal value on preset 'clean' is 0"),
        (["--param", "plant.seed"], "expected plant.NAME with NAME one of"),
        (["--param", "controller.w0"], "expected plant.NAME"),
        (["--factors", "0.5,-1"], "not a number > 0"),
        (["--factors", "0.5,x"], "'x' is not a number"),
        (["--factors", "1,1.0"], "given twice"),
        (["--estimators", "kalman,nope"], "unknown estimator 'nope'"),
        (["--graph"], "not an option of robustness"),
    ]
    for extra, words in cases:
        out = tmp_path / "never"
        proc = run_cli("experiment", "robustness", *extra, "--out", str(out))
        assert proc.returncode == 2, (extra, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (extra, proc.stderr)
        assert not out.exists()
    proc = run_cli("experiment", "fig8", "--factors", "0.5", "--out", str(tmp_path / "f"))
    assert proc.returncode == 2 and "robustness only" in proc.stderr
