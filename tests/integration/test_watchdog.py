"""The plant's command watchdog: a stalled controller in real time, or a cut link."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from tests.conftest import BIN
from tests.integration.test_two_hosts import TwoHosts, two_hosts  # noqa: F401  (fixture)
from twomass_bags.bagio import read_events, read_run
from twomass_common import topics

# An active load of 0.5 p.u. from 0.1 s: the controller holds me near 0.5 p.u., so a
# ramp to zero is plain to see in the plant's state.
LOADED = """\
name: loaded
duration: {duration}
w_ref: {{interp: step, points: [[0.0, 0.0], [0.02, 0.3]]}}
mL: {{interp: step, points: [[0.0, 0.0], [0.1, 0.5]]}}
"""


def _scenario(tmp_path: Path, duration: float) -> Path:
    p = tmp_path / f"loaded{duration:g}.yaml"
    p.write_text(LOADED.format(duration=duration))
    return p


def events(bag: Path) -> list[dict[str, Any]]:
    """The JSON events recorded on /twomass/events, in order."""
    return read_events(bag)


def check_trip_and_resume(bag: Path, after_s: float = 0.3) -> tuple[dict[str, Any],
                                                                     dict[str, Any]]:
    """The trip the test caused (after ``after_s``) and its resume; me near zero between.

    A loaded machine may trip the watchdog on its own too (at the start above all, when
    the processes are still warming up, or when the plant itself stalls): the trip that
    the test caused is the one the plant ran the most periods through, once the load is
    held (a stalled plant's trip may last long, but it publishes no state meanwhile).
    """
    evs = [e for e in events(bag) if e.get("node") == "/plant"]
    pairs = []
    for i, e in enumerate(evs):
        if e["event"] == "command_timeout" and e["t"] > after_s:
            after = [r for r in evs[i + 1:] if r["event"] == "command_resumed"]
            if after:  # (a last trip may be the end of the run, when commands stop)
                pairs.append((e, after[0]))
    assert pairs, evs
    st = read_run(bag).topic(topics.STATE)
    t = st.t_ns / 1e9
    trip, resume = max(pairs, key=lambda p: int(((t > p[0]["t"]) & (t < p[1]["t"])).sum()))
    assert trip["t"] < resume["t"]
    me = st["me"]
    assert np.isfinite(st.values).all()
    # The load was held before the trip; while tripped me reached zero (after the ramp
    # and the torque loop's lag).
    before = me[t < trip["t"]]
    assert before.size and np.abs(before).max() > 0.2, before
    while_tripped = me[(t > trip["t"]) & (t < resume["t"])]
    assert while_tripped.size and np.abs(while_tripped).min() < 0.05, while_tripped
    return trip, resume


def test_stopped_controller_trips_the_watchdog_and_the_plant_resumes(
        ros_env: dict[str, str], tmp_path: Path) -> None:
    """SIGSTOP the controller of a one-host real-time run for 0.5 s, then SIGCONT: the plant
    says command_timeout and command_resumed on /twomass/events, its me ramps to zero in
    between, the run completes and the bag is readable."""
    bag = tmp_path / "wd.bag"
    proc = subprocess.Popen(
        [str(BIN / "twomass"), "launch", "--scenario", str(_scenario(tmp_path, 3.0)),
         "--plant", "clean", "--mode", "realtime", "--record", str(bag)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ros_env)
    pids: dict[str, int] = {}
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            m = re.search(r"started (\S+) \(.*pid (\d+)\)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            if "connected" in line:
                break
        if "/controller" not in pids:
            out, err = proc.communicate(timeout=60)
            raise AssertionError(f"no controller started: {pids}\n{out}\n{err}")
        time.sleep(1.2)  # into the loaded part of the run, not a timing assertion
        os.kill(pids["/controller"], signal.SIGSTOP)
        try:
            time.sleep(0.5)
        finally:
            os.kill(pids["/controller"], signal.SIGCONT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out + err
    trip, _ = check_trip_and_resume(bag)
    assert "ramps to zero" in trip["reason"]


def test_cut_link_trips_the_plant_safely_and_it_recovers(two_hosts: TwoHosts,  # noqa: F811
                                                         tmp_path: Path) -> None:
    """A real-time run spread over two hosts; the link between them is down for 1 s: the
    plant trips and recovers, both hosts end without a crash, and each host's bag (the
    plant's host records too) is readable and shows the trip."""
    scen = _scenario(tmp_path, 4.0)
    bag_a, bag_b = tmp_path / "a.bag", tmp_path / "b.bag"
    common = ["launch", "--scenario", str(scen), "--plant", "clean", "--mode", "realtime"]
    a = two_hosts.popen("A", *common, "--nodes", "plant,reference", "--record", str(bag_a))
    b = two_hosts.popen("B", *common, "--nodes", "controller,recorder", "--record",
                        str(bag_b))
    try:
        assert a.stdout is not None
        for line in a.stdout:
            if "connected" in line:
                break
        time.sleep(1.2)  # into the loaded part of the run, not a timing assertion
        two_hosts.link("A", up=False)
        try:
            time.sleep(1.0)
        finally:
            two_hosts.link("A", up=True)
        out_a, err_a = a.communicate(timeout=180)
        out_b, err_b = b.communicate(timeout=180)
    finally:
        for p in (a, b):
            if p.poll() is None:
                p.kill()
                p.wait()
    for code in (a.returncode, b.returncode):
        # Exit 1 (a host that saw the other leave) is an orderly end; a signal is a crash.
        assert code in (0, 1), (out_a, err_a, out_b, err_b)
    assert a.returncode == 0, out_a + err_a
    for bag in (bag_a, bag_b):
        run = read_run(bag)
        assert run.counts[topics.STATE] > 0
    check_trip_and_resume(bag_a)
