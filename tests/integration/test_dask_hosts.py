"""A Monte Carlo on a real Dask cluster: a ``dask scheduler`` and two ``dask worker``
processes, each worker in its own network namespace joined to this one by a veth pair.

The results equal the in-process run to the byte, also when a worker is killed while it
runs a task (the scheduler reruns its tasks on the other one). Needs root (``ip
netns``); skipped with the reason elsewhere.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests.conftest import BIN, run_cli

MC = ("experiment", "montecarlo", "--plants", "6", "--seed", "3", "--vary",
      "plant.T2=0.5:2,plant.Tc=0.8:1.25,plant.eps=0:0.04", "--estimators", "kalman",
      "--duration", "0.5")


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("", 0))
        return int(s.getsockname()[1])


@dataclass
class Cluster:
    """A scheduler here and one worker per namespace; ``workers`` by namespace."""

    address: str
    ns: list[str]
    workers: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)


def _wait_workers(address: str, n: int, timeout: float = 120) -> list[str]:
    from distributed import Client

    with Client(address, timeout="30s") as c:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            ws = list(c.scheduler_info()["workers"])
            if len(ws) >= n:
                return ws
            time.sleep(0.5)
    raise AssertionError(f"{n} workers did not join {address} in {timeout} s")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    """The scheduler on all addresses of this namespace, a worker in each of two new
    namespaces reaching it over its own veth pair; all removed again at the end."""
    if os.geteuid() != 0:
        pytest.skip("workers in namespaces need root (ip netns add needs it)")
    if shutil.which("ip") is None:
        pytest.skip("workers in namespaces need the 'ip' command (iproute2)")
    tag = f"tmd{os.getpid() % 100000}"
    net = f"10.{150 + os.getpid() % 50}"
    ns = [f"{tag}w{i}" for i in range(2)]
    made: list[str] = []
    links: list[str] = []
    procs: list[subprocess.Popen[bytes]] = []
    port = _free_port()
    logs = tmp_path_factory.mktemp("dask")
    try:
        for i, name in enumerate(ns):
            res = _ip("netns", "add", name)
            if res.returncode != 0:
                pytest.skip(f"network namespaces not permitted here: ip netns add: "
                            f"{res.stderr.strip()}")
            made.append(name)
            here, there = f"{tag}h{i}", f"{tag}n{i}"
            sub = f"{net}.{i + 1}"
            steps = [("link", "add", here, "type", "veth", "peer", "name", there),
                     ("link", "set", there, "netns", name),
                     ("addr", "add", f"{sub}.1/24", "dev", here), ("link", "set", here, "up"),
                     ("netns", "exec", name, "ip", "link", "set", "lo", "up"),
                     ("netns", "exec", name, "ip", "addr", "add", f"{sub}.2/24", "dev", there),
                     ("netns", "exec", name, "ip", "link", "set", there, "up")]
            for step in steps:
                res = _ip(*step)
                if step[0] == "link" and step[1] == "add" and res.returncode == 0:
                    links.append(here)
                if res.returncode != 0:
                    pytest.skip(f"network namespaces not usable here: ip {' '.join(step)}: "
                                f"{res.stderr.strip()}")
        env = dict(os.environ)
        sched = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "0.0.0.0",
                                  "--port", str(port), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL,
                                 stderr=(logs / "scheduler.log").open("w"), env=env)
        procs.append(sched)
        c = Cluster(f"tcp://127.0.0.1:{port}", ns)
        for i, name in enumerate(ns):
            sub = f"{net}.{i + 1}"
            # No nanny: killing the process is then the worker's death, not a restart.
            w = subprocess.Popen(["ip", "netns", "exec", name, str(BIN / "dask"), "worker",
                                  f"tcp://{sub}.1:{port}", "--host", f"{sub}.2",
                                  "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                  "--name", name], stdout=subprocess.DEVNULL,
                                 stderr=(logs / f"{name}.log").open("w"), env=env)
            procs.append(w)
            c.workers[name] = w
        _wait_workers(c.address, 2)
        yield c
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for name in made:
            _ip("netns", "del", name)
        for link in links:
            if _ip("link", "show", link).returncode == 0:
                _ip("link", "del", link)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """metrics.json of the Monte Carlo run in one process."""
    out = tmp_path_factory.mktemp("mc") / "one"
    run_cli(*MC, "--out", str(out), check=True)
    return (out / "metrics.json").read_bytes()


@pytest.mark.timeout(600)
def test_montecarlo_on_two_namespaced_workers_equals_in_process(
        cluster: Cluster, reference: bytes, tmp_path: Path) -> None:
    """--scheduler ADDRESS: both workers take plants; metrics.json is the same bytes."""
    out = tmp_path / "mc"
    proc = run_cli(*MC, "--out", str(out), "--scheduler", cluster.address, check=True)
    assert f"on the Dask scheduler {cluster.address}" in proc.stdout
    assert (out / "metrics.json").read_bytes() == reference


@pytest.mark.timeout(600)
def test_a_worker_killed_mid_run_changes_nothing(cluster: Cluster, reference: bytes,
                                                 tmp_path: Path) -> None:
    """$DASK_SCHEDULER_ADDRESS; one worker killed while it runs a plant: its tasks are
    rerun on the other, and metrics.json is still the same bytes."""
    from distributed import Client

    out = tmp_path / "mc"
    env = {**os.environ, "DASK_SCHEDULER_ADDRESS": cluster.address}
    run = subprocess.Popen([str(BIN / "twomass"), *MC, "--out", str(out)], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    victim = cluster.ns[1]
    with Client(cluster.address, timeout="30s") as c:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            busy = {info["name"]: n for addr, n in c.processing().items()
                    for info in [c.scheduler_info()["workers"].get(addr, {})] if n}
            if busy.get(victim):
                break
            assert run.poll() is None, run.communicate()
            time.sleep(0.2)
        else:
            raise AssertionError(f"worker {victim} never got a task")
    cluster.workers[victim].kill()
    cluster.workers[victim].wait()
    _, stderr = run.communicate(timeout=500)
    assert run.returncode == 0, stderr
    assert (out / "metrics.json").read_bytes() == reference
