"""What the launcher refuses before it starts anything, and how it names a busy domain."""

from __future__ import annotations

import pytest

from twomass_bringup.graph import NodeLaunch
from twomass_bringup.launcher import LaunchResult, _one_per_role, run_graph
from twomass_common.errors import ConfigError
from twomass_sim.runconfig import resolve


def test_bad_domain_and_run_id_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """A ROS_DOMAIN_ID out of range and a run id that is no name: one line each."""
    cfg = resolve(scenario="step")
    monkeypatch.setenv("ROS_DOMAIN_ID", "233")
    with pytest.raises(ConfigError, match=r"ROS_DOMAIN_ID='233': expected an integer"):
        run_graph(cfg, scenario="step")
    monkeypatch.setenv("ROS_DOMAIN_ID", "161")
    with pytest.raises(ConfigError, match=r"--run-id '1x': expected a letter"):
        run_graph(cfg, scenario="step", run_id="1x")


def test_two_nodes_in_one_role_are_refused() -> None:
    """Two controllers in one graph: refused, naming both."""
    nodes = [NodeLaunch(n, "", "controller", "twomass-controller", {}, {}, (), [], [])
             for n in ("controller", "controller2")]
    with pytest.raises(ConfigError, match=r"graph 'g': two controller nodes \(/controller "
                                          r"and /controller2\)"):
        _one_per_role(nodes, "g")


def test_real_time_factor() -> None:
    """Simulated over wall-clock time; 0 before the run has a wall time."""
    assert LaunchResult(0, 1000, 0.5, samples_time=1.0).rtf == 2.0
    assert LaunchResult(1, 1000, 0.0, samples_time=1.0).rtf == 0.0


def _result(missed: int, ticks: int, trips: int) -> LaunchResult:
    return LaunchResult(0, 4000, 4.0, watchdog_trips=trips,
                        diagnostics={"/plant": {"ticks": str(ticks), "missed": str(missed)}})


def test_a_real_time_loop_that_did_not_keep_up_is_named() -> None:
    """Over 1 % of the plant's periods missed, or any watchdog trip: one warning with
    the figures; a run that kept its period, or one without diagnostics, says nothing."""
    assert _result(30, 3970, 0).keep_up_warning() == ""
    assert LaunchResult(0, 4000, 4.0).keep_up_warning() == ""
    missed = _result(459, 3541, 0).keep_up_warning()
    assert "/plant missed 459 of 4000 periods (11.5 %)" in missed
    assert "tripped 0 times" in missed and "--realtime-priority" in missed
    assert "tripped 3 times" in _result(0, 4000, 3).keep_up_warning()
