"""The recorder node over DDS: SIGKILL mid-run then repair, play -> record round trip, a
stopped recorder waited for in lockstep."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import BIN, run_cli
from twomass_bags.bagio import read_run
from twomass_bags.codec import JointStateCodec
from twomass_bags.codec import typestore as _typestore
from twomass_bags.writer import BagRecorder
from twomass_common import topics
from twomass_testing import GraphProcess

PLAYED = (topics.MEASUREMENT, topics.STATE, topics.COMMAND)


def _source_bag(path: Path, n: int) -> None:
    """n samples at 1 kHz of three contract topics plus the latched run_info string."""
    t = np.arange(n, dtype=np.int64) * 1_000_000
    k = np.arange(n, dtype=float)
    rec = BagRecorder(path)
    rec.add(topics.RUN_INFO, topics.STRING)
    ts = _typestore()
    info = ts.types[topics.STRING](data='{"source": "test"}')
    rec.write(topics.RUN_INFO, 0, bytes(ts.serialize_cdr(info, topics.STRING)))
    codecs = {tp: JointStateCodec(("k", "x", "y")) for tp in PLAYED}
    for tp in PLAYED:
        rec.add(tp, topics.JOINT_STATE)
    rows = {tp: c.encode(t, np.c_[k, k * 0.5, -k]) for tp, c in codecs.items()}
    for i in range(n):
        for tp in PLAYED:
            rec.write(tp, int(t[i]), rows[tp][i])
    rec.close()


def _start_recorder(out: Path, env: dict[str, str],
                    storage: str = "mcap") -> subprocess.Popen[str]:
    return subprocess.Popen([str(BIN / "twomass"), "bag", "record", "-o", str(out), "-s",
                             storage],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_subscribed(rec: subprocess.Popen[str], n: int) -> None:
    """Read the recorder's 'recording TOPIC' lines until n topics are subscribed."""
    assert rec.stdout is not None
    seen = 0
    while seen < n:
        line = rec.stdout.readline()
        assert line, "recorder ended early"
        seen += line.startswith("recording /twomass/")


def _messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    from rosbags.rosbag2 import Reader

    out: dict[str, list[tuple[int, bytes]]] = {}
    with Reader(bag) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, bytes(raw)))
    return out


def _padded(raw: bytes) -> bytes:
    """CDR bytes as DDS delivers them: padded to a multiple of 4 (RTPS payload alignment)."""
    return raw + b"\0" * (-len(raw) % 4)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_sigkill_then_repair_keeps_all_but_last_second(tmp_path: Path, ros_env: dict[str, str],
                                                       storage: str) -> None:
    """A recorder killed mid-run, repaired: every message older than 1 s before the kill is in."""
    src, out = tmp_path / "src.bag", tmp_path / "rec.bag"
    _source_bag(src, 6000)
    rec = _start_recorder(out, ros_env, storage)
    player = subprocess.Popen([str(BIN / "twomass"), "bag", "play", str(src), "--wait", "20"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                              env=ros_env)
    try:
        _wait_subscribed(rec, len(PLAYED) + 1)
        time.sleep(2.5)
        kill_ns = time.time_ns()
        rec.send_signal(signal.SIGKILL)
        rec.wait()
    finally:
        player.send_signal(signal.SIGINT)
        player.wait(timeout=20)
        if rec.poll() is None:
            rec.kill()
    assert not (out / "metadata.yaml").exists()
    run_cli("bag", "repair", str(out), check=True, env=ros_env)
    got = _messages(out)
    for tp in PLAYED:
        log_t = np.array([t for t, _ in got[tp]])
        k = read_run(out).topic(tp)["k"]
        assert k[0] == 0  # subscribed before the player began
        np.testing.assert_array_equal(k, np.arange(k.size))  # no gap
        # all that arrived more than 1 s before the kill is there (and then some)
        assert log_t[-1] >= kill_ns - 1_000_000_000, (kill_ns - log_t[-1]) / 1e9


@pytest.mark.parametrize("rate", [2.0])
def test_play_then_record_gives_same_messages(tmp_path: Path, ros_env: dict[str, str],
                                              rate: float) -> None:
    """Play -> record gives back identical messages, spaced by the original timing / rate."""
    src, out = tmp_path / "src.bag", tmp_path / "rec.bag"
    n = 2000
    _source_bag(src, n)
    rec = _start_recorder(out, ros_env)
    try:
        _wait_subscribed(rec, 0)
        run_cli("bag", "play", str(src), "--rate", str(rate), "--wait", "20", check=True,
                env=ros_env)
        time.sleep(1.0)
        rec.send_signal(signal.SIGINT)
        stdout, _ = rec.communicate(timeout=20)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0
    assert f"{topics.STATE}: {n}" in stdout
    a, b = _messages(src), _messages(out)
    for tp in (*PLAYED, topics.RUN_INFO):
        assert [_padded(r) for _, r in b[tp]] == [_padded(r) for _, r in a[tp]], tp
    for tp in PLAYED:
        ta = np.array([t for t, _ in a[tp]], dtype=float)
        tb = np.array([t for t, _ in b[tp]], dtype=float)
        # Receive times follow the bag times / rate. The whole span only rules out gross
        # faults, real time (span x2) or no pacing at all (span ~0): a player that fell
        # behind on the shared machine catches up in a burst (one start 200 ms late
        # left 0.79 of the span). The pace itself is the windows' check below.
        span_a, span_b = ta[-1] - ta[0], tb[-1] - tb[0]
        assert 0.6 * span_a / rate < span_b < 1.25 * span_a / rate
        # The pace over windows of 200 messages: the median is what the player held,
        # whatever a start-up burst or a stall on the loaded machine did to a few windows.
        w = 200
        scale = float(np.median((tb[w:] - tb[:-w]) / (ta[w:] - ta[:-w])))
        assert scale == pytest.approx(1 / rate, rel=0.15)


def test_a_stopped_recorder_is_waited_for_in_lockstep(launch_graph: Any,
                                                      tmp_path: Path) -> None:
    """SIGSTOP of the recorder for 2.5 s in a lockstep run: the plant waits for it, and the
    bag holds every sample of every sample topic, once each."""
    bag = tmp_path / "stopped.bag"
    g: GraphProcess = launch_graph("--scenario", "closed_loop", "--plant", "rig",
                                   "--feedback", "true", "--record", str(bag))
    rec = g.pid_of("/recorder")
    g.wait_connected()
    time.sleep(0.5)  # into the run
    os.kill(rec, signal.SIGSTOP)
    time.sleep(2.5)
    os.kill(rec, signal.SIGCONT)
    assert g.wait(180.0) == 0, g.output
    run = read_run(bag)
    for tp in (topics.MEASUREMENT, topics.STATE, topics.COMMAND, topics.REFERENCE):
        t = run.topic(tp).t_ns
        assert t.size == 4000 and (np.diff(t) == 1_000_000).all(), (tp, t.size)


def test_samples_a_stopped_recorder_missed_in_real_time_are_counted(
        launch_graph: Any, tmp_path: Path) -> None:
    """SIGSTOP of the recorder for 2 s in real time (time does not wait): the samples it
    never received are counted per topic from what the nodes report publishing, written
    into the bag's metadata, shown by `bag info`, and the launch fails naming them."""
    bag = tmp_path / "rt_stopped.bag"
    g: GraphProcess = launch_graph("--scenario", "closed_loop", "--plant", "clean",
                                   "--mode", "realtime", "--record", str(bag))
    rec = g.pid_of("/recorder")
    g.wait_connected()  # stopped before the run starts, it would miss nothing
    time.sleep(0.5)
    os.kill(rec, signal.SIGSTOP)
    time.sleep(2.0)
    os.kill(rec, signal.SIGCONT)
    assert g.wait(180.0) != 0
    last = g.output.strip().splitlines()[-1]
    assert "missed" in last and "samples the graph published" in last, last
    info = json.loads(run_cli("bag", "info", str(bag), "--json", check=True).stdout)
    assert info["missed"] and all(n > 0 for n in info["missed"].values()), info["missed"]
    assert set(info["missed"]) <= {t["name"] for t in info["topics"]}


def test_a_recording_that_joins_a_running_graph_owes_only_what_came_after(
        launch_graph: Any, ros_env: dict[str, str], tmp_path: Path) -> None:
    """`bag record` started 2 s into a real-time run and stopped with SIGINT: what the
    nodes published before it joined is not counted as missed (exit 0, nothing listed)."""
    scen = tmp_path / "long.yaml"
    scen.write_text("name: long\nduration: 60.0\nw_ref: {interp: step, points: "
                    "[[0.0, 0.0], [0.2, 0.3]]}\nmL: {interp: step, points: [[0.0, 0.0]]}\n")
    launch_graph("--scenario", str(scen), "--plant", "clean", "--mode", "realtime",
                 "--keep-running")
    time.sleep(2.0)
    out = tmp_path / "joined.bag"
    rec = _start_recorder(out, ros_env)
    try:
        _wait_subscribed(rec, 4)
        time.sleep(3.0)  # at least two diagnostics rounds (1 s each)
        rec.send_signal(signal.SIGINT)
        _, err = rec.communicate(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, err
    info = json.loads(run_cli("bag", "info", str(out), "--json", check=True).stdout)
    assert not info.get("missed"), info["missed"]
    counts = {t["name"]: t["count"] for t in info["topics"]}
    assert counts[topics.MEASUREMENT] > 1000, counts  # about 3 s at 1 kHz
