"""`twomass estimator start`: one estimator per name, and none outlives its run."""

from __future__ import annotations

import os
import re
import subprocess
from typing import Any

from tests.conftest import BIN, run_cli
from twomass_testing import GraphProcess
from twomass_testing.processes import process_alive, wait_ended


def _started_pid(stdout: str) -> int:
    """The pid `estimator start` printed."""
    m = re.search(r"pid (\d+)", stdout)
    assert m, stdout
    return int(m.group(1))


def test_two_starts_of_one_name_at_once_start_one(launch_graph: Any) -> None:
    """Two `estimator start kalman` at the same moment: exactly one starts, the other is
    refused in one line with exit 2; the run's end then ends the one that started."""
    g: GraphProcess = launch_graph("--scenario", "step", "--plant", "clean", "--mode",
                                   "realtime", "--keep-running")
    env = dict(os.environ)
    argv = [str(BIN / "twomass"), "estimator", "start", "kalman", "--timeout", "120"]
    procs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=env) for _ in range(2)]
    outs = [p.communicate(timeout=180) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], outs
    refused = next(err for p, (_, err) in zip(procs, outs, strict=True) if p.returncode == 2)
    lines = refused.strip().splitlines()
    assert len(lines) == 1 and "runs already" in lines[0], refused
    pid = _started_pid(next(out for p, (out, _) in zip(procs, outs, strict=True)
                            if p.returncode == 0))
    assert process_alive(pid)
    assert g.stop() == 0, g.output
    assert not wait_ended([pid], 10.0), "the started estimator outlived its run by 10 s"


def test_a_started_estimator_ends_with_a_killed_launcher(launch_graph: Any) -> None:
    """SIGKILL of the launcher: an estimator started into its run ends within seconds, and
    the next start of that name on a new run is not refused by what is left of the old."""
    g: GraphProcess = launch_graph("--scenario", "step", "--plant", "clean", "--mode",
                                   "realtime", "--keep-running")
    env = dict(os.environ)
    res = run_cli("estimator", "start", "luenberger", "--timeout", "120", env=env,
                  timeout=180)
    assert res.returncode == 0, res.stderr
    pid = _started_pid(res.stdout)
    g.kill()
    assert not wait_ended([pid], 10.0), \
        "the started estimator outlived its killed launcher by 10 s"
    launch_graph("--scenario", "step", "--plant", "clean", "--mode", "realtime",
                 "--keep-running")
    res = run_cli("estimator", "start", "luenberger", "--timeout", "120", env=env,
                  timeout=180)
    assert res.returncode == 0, res.stderr
