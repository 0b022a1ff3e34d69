"""The launcher's processes, without a graph: exit texts, labels, log tails, the stop order."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from twomass_bringup.graph import NodeLaunch
from twomass_bringup.processes import Proc, Processes, exit_text


def _node(name: str, role: str, process: str = "", required: bool = True) -> NodeLaunch:
    return NodeLaunch(name, "", role, f"twomass-{role}", {}, {}, (), [], [], process=process,
                      required=required)


def _sleeper(tmp_path: Path, name: str) -> subprocess.Popen[bytes]:
    """A process that ends on SIGINT, as a node does, and says so."""
    code = ("import signal, sys, time\n"
            f"signal.signal(signal.SIGINT, lambda *a: (print('{name}', time.monotonic(), "
            "flush=True), sys.exit(0)))\nprint('ready', flush=True)\ntime.sleep(60)\n")
    popen = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    assert popen.stdout is not None and popen.stdout.readline() == b"ready\n"
    return popen


def test_exit_text() -> None:
    """Exit codes and signals in words."""
    assert exit_text(0) == "exit code 0" and exit_text(2) == "exit code 2"
    assert exit_text(-signal.SIGKILL) == "killed by SIGKILL"
    assert exit_text(-200) == "killed by signal 200"


def test_proc_label_fqns_required_and_tail(tmp_path: Path) -> None:
    """A shared process names its nodes; it is required when one of them is."""
    log = tmp_path / "p.log"
    log.write_text("one\n\n two \nthree\nfour\n")
    popen = subprocess.Popen([sys.executable, "-c", "pass"])
    popen.wait()
    alone = Proc(_node("recorder", "recorder", required=False), popen, log)
    assert alone.label == "node /recorder" and alone.fqns == ["/recorder"]
    assert not alone.required
    members = [_node("plant", "plant", "loop"), _node("estimator_a", "estimator", "loop",
                                                      required=False)]
    shared = Proc(members[0], popen, log, members)
    assert shared.label == "process loop (nodes /plant, /estimator_a)" and shared.required
    assert shared.tail() == " two  | three | four"
    assert Proc(members[0], popen, tmp_path / "none.log").tail() == ""


def test_stop_ends_the_recorder_last(tmp_path: Path) -> None:
    """SIGINT to every process, the recorder only once the others have exited."""
    procs = Processes([], tmp_path, print)
    for name, role in (("recorder", "recorder"), ("plant", "plant")):
        procs.procs.append(Proc(_node(name, role), _sleeper(tmp_path, name), tmp_path / "l"))
    assert procs.stop() == []
    ends = {}
    for p in procs.procs:
        assert p.popen.returncode == 0 and p.popen.stdout is not None
        name, at = p.popen.stdout.read().decode().split()
        ends[name] = float(at)
    assert ends["recorder"] > ends["plant"]
    assert procs.dead() is procs.procs[0]
    assert procs.dead(allow="/recorder") is procs.procs[1]
