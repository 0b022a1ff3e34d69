"""CPU and priority planning of the sample nodes, without starting any."""

from __future__ import annotations

import os

import pytest

from twomass_bringup import scheduling
from twomass_bringup.graph import NodeLaunch
from twomass_bringup.scheduling import cpu_plan, rt_refusal, sched_env
from twomass_common.environment import ENV_CPUS, ENV_PRIORITY
from twomass_common.errors import ConfigError


def _node(name: str, role: str) -> NodeLaunch:
    return NodeLaunch(name, "", role, f"twomass-{role}", {}, {}, (), [], [])


LOCAL = [_node("plant", "plant"), _node("reference", "reference"),
         _node("controller", "controller"), _node("estimator_nn_ff", "estimator"),
         _node("estimator_kalman", "estimator"), _node("recorder", "recorder")]


@pytest.fixture
def two_cpus(monkeypatch: pytest.MonkeyPatch) -> None:
    """This process may use CPUs 2 and 5."""
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {5, 2})


@pytest.fixture
def fifo_allowed(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """SCHED_FIFO is permitted; the policies tried are kept."""
    tried: list[int] = []
    monkeypatch.setattr(os, "sched_setscheduler", lambda pid, pol, prm: tried.append(pol))
    return tried


def test_no_plan_without_cpus() -> None:
    """No ``--cpus`` or ``none``: nothing pinned."""
    assert cpu_plan(LOCAL, None, print) == {} and cpu_plan(LOCAL, "none", print) == {}


def test_auto_puts_plant_and_reference_on_the_first_cpu(two_cpus: None) -> None:
    """``auto``: plant and reference on the first CPU, the other sample nodes on the second."""
    assert cpu_plan(LOCAL, "auto", print) == {
        "/plant": {2}, "/reference": {2}, "/controller": {5}, "/estimator_nn_ff": {5},
        "/estimator_kalman": {5}}


def test_auto_on_one_cpu_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    """``auto`` with one CPU: nothing pinned, one line why."""
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3})
    said: list[str] = []
    assert cpu_plan(LOCAL, "auto", said.append) == {}
    assert said == ["CPU pinning not applied: this process may use CPU 3 only"]


def test_rules_by_name_win_over_roles(two_cpus: None) -> None:
    """``NAME=CPU``: a node's name before its role; nodes named by neither stay unpinned."""
    assert cpu_plan(LOCAL, "estimator=5, estimator_kalman=2,plant=2", print) == {
        "/plant": {2}, "/estimator_nn_ff": {5}, "/estimator_kalman": {2}}


@pytest.mark.parametrize(("cpus", "match"), [
    ("plant", r"--cpus 'plant': expected auto, none or NAME=CPU"),
    ("plant=x", r"expected auto, none or NAME=CPU"),
    ("=2", r"expected auto, none or NAME=CPU"),
    ("plant=3", r"--cpus plant=3: CPU 3 is not available here \(expected one of: 2, 5\)"),
    ("viewer=2", r"no node or role 'viewer' on this host"),
])
def test_bad_cpus_are_refused(two_cpus: None, cpus: str, match: str) -> None:
    """Bad syntax, a CPU not available, an unknown name: one ConfigError line each."""
    with pytest.raises(ConfigError, match=match):
        cpu_plan(LOCAL, cpus, print)


def test_rt_refusal_range_permission_and_success(monkeypatch: pytest.MonkeyPatch,
                                                 fifo_allowed: list[int]) -> None:
    """Out of range: refused; permitted: "" and the policy undone; not permitted: why."""
    hi = os.sched_get_priority_max(os.SCHED_FIFO)
    with pytest.raises(ConfigError, match=rf"--realtime-priority {hi + 1}: expected 1 to {hi}"):
        rt_refusal(hi + 1)
    assert rt_refusal(80) == ""
    assert fifo_allowed == [os.SCHED_FIFO, os.sched_getscheduler(0)]

    def refuse(pid: int, pol: int, prm: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    assert rt_refusal(80) == "Operation not permitted"


def test_sched_env_for_sample_nodes_only(two_cpus: None, fifo_allowed: list[int]) -> None:
    """Priority for the sample nodes (not the recorder), CPUs where planned, one summary."""
    said: list[str] = []
    env = sched_env(LOCAL, 80, "auto", said.append)
    assert env["/plant"] == {ENV_PRIORITY: "80", ENV_CPUS: "2"}
    assert env["/estimator_kalman"] == {ENV_PRIORITY: "80", ENV_CPUS: "5"}
    assert "/recorder" not in env
    assert said == ["sample nodes: SCHED_FIFO priority 80 scheduling; plant on CPU 2, "
                    "reference on CPU 2, controller on CPU 5, estimator_nn_ff on CPU 5, "
                    "estimator_kalman on CPU 5"]
    assert sched_env(LOCAL, 0, None, said.append) == {} and len(said) == 1


def test_sched_env_without_permission_runs_normal(monkeypatch: pytest.MonkeyPatch) -> None:
    """SCHED_FIFO not permitted: said once, and no node gets a priority."""
    monkeypatch.setattr(scheduling, "rt_refusal", lambda prio: "Operation not permitted")
    said: list[str] = []
    assert sched_env(LOCAL, 50, None, said.append) == {}
    assert said == ["real-time priority 50 not permitted here (Operation not permitted); the "
                    "nodes run with normal scheduling"]
