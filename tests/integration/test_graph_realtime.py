"""Real-time mode: every node on wall-clock timers, period statistics on /diagnostics."""

from __future__ import annotations

import re
from pathlib import Path

from tests.conftest import run_cli
from twomass_bags.bagio import read_run
from twomass_common import topics

SHORT = """\
name: short
duration: 0.5
w_ref: {interp: step, points: [[0.0, 0.0], [0.02, 0.3]]}
"""


def test_realtime_run_reports_jitter_and_deadlines(ros_env: dict[str, str],
                                                   tmp_path: Path) -> None:
    """A real-time run ends with a jitter/deadline line for every stepping node, records
    /diagnostics, and its plant samples are in order and within the scenario."""
    scen = tmp_path / "short.yaml"
    scen.write_text(SHORT)
    bag = tmp_path / "rt.bag"
    res = run_cli("launch", "--scenario", str(scen), "--plant", "clean", "--mode", "realtime",
                  "--record", str(bag), env=ros_env, timeout=120, check=True)
    lines = {m.group(1): m.group(0) for m in re.finditer(
        r"^twomass launch: (/\w+): (\d+) periods, missed (\d+) \(([\d.]+) %\), jitter p50 "
        r"([\d.]+) us, p99 ([\d.]+) us", res.stdout, re.M)}
    assert {"/plant", "/reference", "/controller"} <= set(lines), res.stdout
    run = read_run(bag)
    assert run.counts["/diagnostics"] > 0
    assert run.info["mode"] == "realtime"
    t = run.topic(topics.STATE).t_ns
    # Late steps leave gaps (time does not wait), never repeats; the run ends at 0.5 s.
    assert (t[1:] > t[:-1]).all() and t[0] == 0 and t[-1] < 500_000_000
    cmd = run.topic(topics.COMMAND)
    assert set(cmd.frame_ids) == {"true"} and len(cmd) > 0
    # One command per measurement, none after the plant ended: the bag exports.
    assert (cmd.t_ns[1:] > cmd.t_ns[:-1]).all() and cmd.t_ns[-1] <= t[-1]
    csv = tmp_path / "rt.csv"
    run_cli("bag", "export", str(bag), "--csv", str(csv), env=ros_env, timeout=60, check=True)
    assert csv.read_text().count("\n") > 1
