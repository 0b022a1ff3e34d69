"""Lock files of this machine: one graph per domain, one estimator per name."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from twomass_common.errors import ConfigError
from twomass_nodes import locks
from twomass_nodes.locks import busy_domain, domain_lock

HOLD = """
import sys, time
from pathlib import Path
from twomass_nodes import locks
locks.LOCK_DIR = Path(sys.argv[1])
with locks.domain_lock("77", whole_graph=sys.argv[2] == "whole"):
    print("held", flush=True)
    time.sleep(60)
"""
Holder = Callable[[str], "subprocess.Popen[str]"]


@pytest.fixture
def holder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Holder]:
    """Start another process that holds domain 77's lock, whole or shared; kill it after."""
    monkeypatch.setattr(locks, "LOCK_DIR", tmp_path)
    procs: list[subprocess.Popen[str]] = []

    def start(kind: str) -> subprocess.Popen[str]:
        p = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path), kind],
                             stdout=subprocess.PIPE, text=True)
        assert p.stdout is not None and p.stdout.readline().strip() == "held"
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.kill()
        p.wait()


def test_a_whole_graph_excludes_another_launch(holder: Holder) -> None:
    """While another process runs a whole graph on the domain, no launch gets the lock."""
    holder("whole")
    for whole in (True, False):
        with pytest.raises(ConfigError, match="ROS_DOMAIN_ID=77"), \
                domain_lock("77", whole_graph=whole):
            pass


def test_parts_of_a_run_coexist_but_exclude_a_whole_graph(holder: Holder) -> None:
    """Two --nodes launches share the lock; a whole graph beside them is refused."""
    holder("part")
    with domain_lock("77", whole_graph=False):
        pass
    with pytest.raises(ConfigError, match="another twomass launch on this machine"), \
            domain_lock("77", whole_graph=True):
        pass


def test_the_lock_goes_with_its_process(holder: Holder) -> None:
    """A killed holder leaves nothing behind; the lock is re-entrant within one process."""
    p = holder("whole")
    p.kill()
    p.wait()
    with domain_lock("77", whole_graph=True), domain_lock("77", whole_graph=True):
        pass


def test_an_invalid_domain_takes_no_lock(tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """A domain that is not a number is left to the launcher's own check."""
    monkeypatch.setattr(locks, "LOCK_DIR", tmp_path)
    with domain_lock("../x", whole_graph=True):
        pass
    assert list(tmp_path.iterdir()) == []


def test_busy_domain_names_what_was_found_and_a_free_domain() -> None:
    """The refusal lists at most four findings and suggests the next domain."""
    msg = busy_domain("232", [f"/n{i}" for i in range(6)])
    assert "ROS_DOMAIN_ID=232 (found /n0, /n1, /n2, /n3)" in msg
    assert msg.endswith("e.g. ROS_DOMAIN_ID=0 twomass launch ...")


def test_domain_held_tells_a_running_launch_from_none(holder: Holder) -> None:
    """None where no launch ever ran here; True while one holds the domain; False after."""
    assert locks.domain_held("77") is None
    p = holder("part")
    assert locks.domain_held("77") is True
    p.kill()
    p.wait()
    assert locks.domain_held("77") is False


def test_one_estimator_lock_per_name_and_domain(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """A held name is refused in one line; another name or domain is free; closing frees."""
    monkeypatch.setattr(locks, "LOCK_DIR", tmp_path)
    fd = locks.estimator_lock("77", "kalman")
    assert fd is not None
    with pytest.raises(ConfigError, match="estimator kalman runs already on ROS_DOMAIN_ID=77"):
        locks.estimator_lock("77", "kalman")
    for dom, name in (("77", "luenberger"), ("78", "kalman")):
        other = locks.estimator_lock(dom, name)
        assert other is not None
        os.close(other)
    os.close(fd)
    again = locks.estimator_lock("77", "kalman")
    assert again is not None
    os.close(again)
