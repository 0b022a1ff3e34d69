"""``twomass evaluate --suite``: eq. 12 per held-out profile and the worst-to-testing ratio."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import one_line_error, run_cli
from twomass_common.errors import ConfigError
from twomass_sim.suite import REFERENCE, evaluate_suite, format_suite, suite_configs


def test_suite_configs_put_testing_first_and_keep_each_profiles_tuning() -> None:
    """testing, then the profiles asked for; passive_w30 runs at w0 = 30, xi = 0.5."""
    cfgs = suite_configs(["passive_w30"])
    assert list(cfgs) == [REFERENCE, "passive_w30"]
    c = cfgs["passive_w30"].controller
    assert (c.w0, c.xi) == (30.0, 0.5) and cfgs["passive_w30"].feedback == "true"
    with pytest.raises(ConfigError, match="--profiles nosuch"):
        suite_configs(["nosuch"])


def test_evaluate_suite_scores_every_profile_and_the_ratio() -> None:
    """Figures per profile and estimator, the ratio worst held-out / testing, a table."""
    res = evaluate_suite(["luenberger"], profiles=["low_speed"])
    assert list(res["profiles"]) == [REFERENCE, "low_speed"]
    f = {p: res["profiles"][p]["estimators"]["luenberger"] for p in res["profiles"]}
    r = res["ratio"]["luenberger"]
    for s in ("w2", "ms"):
        assert r[s] == pytest.approx(f["low_speed"][s]["eq12_percent"]
                                     / f[REFERENCE][s]["eq12_percent"])
        assert r[f"worst_{s}"] == "low_speed"
    text = format_suite(res)
    assert "luenberger" in text and "worst/testing" in text and "low_speed" in text


def test_cli_suite_prints_the_table_and_writes_suite_json(tmp_path: Path) -> None:
    """--suite --out DIR: the table on stdout, DIR/suite.json; again without --force: refused."""
    out = tmp_path / "suite"
    proc = run_cli("evaluate", "--suite", "--profiles", "low_speed", "--estimators",
                   "luenberger", "--out", str(out), check=True)
    assert "worst/testing" in proc.stdout
    doc = json.loads((out / "suite.json").read_text())
    assert set(doc["profiles"]) == {"testing", "low_speed"}
    assert doc["profiles"]["low_speed"]["unseen"] == "low-speed holds"
    one_line_error(run_cli("evaluate", "--suite", "--profiles", "low_speed", "--estimators",
                           "luenberger", "--out", str(out)), "already exists")


@pytest.mark.parametrize(("args", "words"), [
    (["--suite", "--profiles", "nosuch"], "--profiles nosuch"),
    (["--suite", "--estimators", "nosuch"], "unknown estimator"),
    (["--suite", "--bag", "x"], "--suite with --bag"),
    (["--profiles", "low_speed", "--bag", "x", "--out", "y"], "go with --suite"),
    ([], "--bag: missing")])
def test_cli_suite_bad_args_are_one_line(args: list[str], words: str) -> None:
    """Bad --suite arguments: one line, exit 2, before any simulation."""
    one_line_error(run_cli("evaluate", *args, timeout=60), words)
