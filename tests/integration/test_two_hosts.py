"""The graph spread over two hosts: two network namespaces joined by a veth pair.

Host A runs the plant and the reference, host B the controller, the estimators and the
recorder, each with its own ``twomass launch --nodes``; DDS finds the other side over
the veth subnet. Needs root (``ip netns``); skipped with the reason elsewhere.
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import BIN, next_domain_id
from twomass_bags.bagio import read_run, sample_table

_RUNS = itertools.count()

SCENARIO = """\
name: short
duration: {duration}
w_ref: {{interp: step, points: [[0.0, 0.0], [0.02, 0.3]]}}
mL: {{interp: step, points: [[0.0, 0.0], [0.1, 0.5]]}}
"""


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


@dataclass
class TwoHosts:
    """Two network namespaces A and B, each a host with its own address on one subnet."""

    ns: dict[str, str]
    dev: dict[str, str]
    ip: dict[str, str]
    env: dict[str, dict[str, str]] = field(default_factory=dict)

    def argv(self, host: str, *args: str) -> list[str]:
        """``twomass ARGS`` run on ``host``."""
        return ["ip", "netns", "exec", self.ns[host], str(BIN / "twomass"), *args]

    def popen(self, host: str, *args: str) -> subprocess.Popen[str]:
        """Start ``twomass ARGS`` on ``host`` (output piped)."""
        return subprocess.Popen(self.argv(host, *args), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=self.env[host])

    def run(self, host: str, *args: str, timeout: float = 300
            ) -> subprocess.CompletedProcess[str]:
        """Run ``twomass ARGS`` on ``host`` to its end."""
        return subprocess.run(self.argv(host, *args), capture_output=True, text=True,
                              env=self.env[host], timeout=timeout, check=False)

    def link(self, host: str, *, up: bool) -> None:
        """Take ``host``'s end of the link down or up."""
        res = _ip("netns", "exec", self.ns[host], "ip", "link", "set", self.dev[host],
                  "up" if up else "down")
        assert res.returncode == 0, res.stderr


@pytest.fixture
def two_hosts() -> Iterator[TwoHosts]:
    """Namespaces A and B (names unique to this test run), a veth pair between them, DDS
    over that subnet only; all removed again at the end."""
    if os.geteuid() != 0:
        pytest.skip("two hosts need network namespaces: not root (ip netns add needs it)")
    if shutil.which("ip") is None:
        pytest.skip("two hosts need network namespaces: no 'ip' command (iproute2)")
    n = next(_RUNS)
    tag = f"tm{os.getpid() % 100000}{n}"  # interface names: at most 15 characters
    ns = {"A": f"{tag}a", "B": f"{tag}b"}
    dev = {"A": f"{tag}va", "B": f"{tag}vb"}
    net = f"10.{200 + os.getpid() % 50}.{n % 250 + 1}"
    ip = {"A": f"{net}.1", "B": f"{net}.2"}
    made: list[str] = []
    try:
        for h in ("A", "B"):
            res = _ip("netns", "add", ns[h])
            if res.returncode != 0:
                pytest.skip(f"network namespaces not permitted here: ip netns add: "
                            f"{res.stderr.strip()}")
            made.append(ns[h])
        steps = [("link", "add", dev["A"], "type", "veth", "peer", "name", dev["B"])]
        for h in ("A", "B"):
            steps.append(("link", "set", dev[h], "netns", ns[h]))
        for h in ("A", "B"):
            pre = ("netns", "exec", ns[h], "ip")
            steps += [(*pre, "link", "set", "lo", "up"),
                      (*pre, "addr", "add", f"{ip[h]}/24", "dev", dev[h]),
                      (*pre, "link", "set", dev[h], "up")]
        for step in steps:
            res = _ip(*step)
            if res.returncode != 0:
                pytest.skip(f"network namespaces not usable here: ip {' '.join(step)}: "
                            f"{res.stderr.strip()}")
        other = {"A": "B", "B": "A"}
        base = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
        hosts = TwoHosts(ns, dev, ip)
        # A domain of this test's own: the namespaces share the machine's launch locks
        # (/tmp), so a fixed one met another worker's test that had drawn it.
        dom = str(next_domain_id())
        for h in ("A", "B"):
            hosts.env[h] = {**base, "ROS_DOMAIN_ID": dom,
                            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                            "ROS_STATIC_PEERS": ip[other[h]],
                            # UDP only: two namespaces of one machine would otherwise share
                            # memory segments, and a cut link would not cut anything.
                            "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
        yield hosts
    finally:
        for name in made:
            _ip("netns", "del", name)  # takes the veth ends in it along
        if _ip("link", "show", dev["A"]).returncode == 0:
            _ip("link", "del", dev["A"])


def _scenario(tmp_path: Path, duration: float) -> Path:
    p = tmp_path / f"short{duration:g}.yaml"
    p.write_text(SCENARIO.format(duration=duration))
    return p


def _table(bag: Path) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in sample_table(read_run(bag)).items()}


def test_two_hosts_lockstep_equals_one_host_to_the_bit(two_hosts: TwoHosts,
                                                       tmp_path: Path) -> None:
    """The joining host started first, then the plant's host: the run is connected over
    the veth link, both hosts exit 0, a stray full graph on the same domain is refused
    meanwhile, and every exported column equals the one-host run's bit for bit."""
    scen = _scenario(tmp_path, 6.0)
    run = ["launch", "--scenario", str(scen), "--plant", "rig", "--feedback", "kalman",
           "--estimators", "kalman,luenberger"]
    one = tmp_path / "one.bag"
    res = two_hosts.run("A", *run, "--record", str(one))
    assert res.returncode == 0, res.stdout + res.stderr

    split = tmp_path / "split.bag"
    b = two_hosts.popen("B", *run, "--nodes",
                        "controller,estimator_kalman,estimator_luenberger,recorder",
                        "--record", str(split))
    a = None
    try:
        time.sleep(1.0)  # the joining host first: it waits for the coordinator
        a = two_hosts.popen("A", *run, "--rate", "1", "--nodes", "plant,reference")
        assert a.stdout is not None
        for line in a.stdout:
            if "connected" in line:
                break
        stray = two_hosts.run("A", "launch", "--scenario", str(scen), timeout=120)
        out_a, err_a = a.communicate(timeout=300)
        out_b, err_b = b.communicate(timeout=300)
    finally:
        for p in (a, b):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    assert a.returncode == 0, out_a + err_a
    assert b.returncode == 0, out_b + err_b
    assert stray.returncode == 2, stray.stdout + stray.stderr
    assert "another twomass graph" in stray.stderr
    assert "run complete" in out_b
    ta, tb = _table(one), _table(split)
    assert set(ta) == set(tb)
    for col, va in ta.items():
        assert va.shape == tb[col].shape, col
        nan = va.dtype.kind == "f"  # a gap is NaN in both, or it is a difference
        assert np.array_equal(va, tb[col], equal_nan=nan), col
    info = read_run(split).info
    assert info["run_id"].startswith("run_")


def test_joining_host_refuses_a_different_run(two_hosts: TwoHosts, tmp_path: Path) -> None:
    """A joining host with another --run-id, or other run options, than the coordinating
    host's is refused in one line (exit 2) and starts nothing; the run itself goes on."""
    scen = _scenario(tmp_path, 20.0)
    run = ["launch", "--scenario", str(scen), "--plant", "clean"]
    # One coordinating host per refusal: it waits for its controller (which never comes)
    # for the launcher's ready timeout, and two refusals in a row on a loaded machine
    # can outlast it.
    for wrong, what in ((["--run-id", "run_other"], "run_first"),
                        (["--set", "controller.w0=45"], "controller.w0")):
        a = two_hosts.popen("A", *run, "--rate", "1", "--run-id", "run_first",
                            "--nodes", "plant,reference")
        try:
            time.sleep(1.0)
            res = two_hosts.run("B", *run, "--nodes", "controller", *wrong, timeout=120)
            alive = a.poll() is None
        finally:
            a.send_signal(2)
            try:
                out_a, err_a = a.communicate(timeout=60)
            finally:
                if a.poll() is None:
                    a.kill()
                    a.wait()
        assert alive, out_a + err_a
        assert res.returncode == 2, res.stdout + res.stderr
        err = res.stderr.strip().splitlines()
        assert len(err) == 1 and what in err[0], err
        assert "started" not in res.stdout
