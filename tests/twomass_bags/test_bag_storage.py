"""Bag writing, info and repair without ROS: round trips, killed writers, bad inputs."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.conftest import run_cli
from twomass_bags.bagio import read_run
from twomass_bags.codec import JointStateCodec
from twomass_bags.info import bag_info
from twomass_bags.repair import needs_repair
from twomass_bags.writer import BagRecorder
from twomass_common import topics
from twomass_common.errors import BagError

N = 400  # samples per topic
TOPICS = {topics.MEASUREMENT: topics.MEASUREMENT_NAMES, topics.STATE: topics.STATE_NAMES}


def _write(path: Path, *, storage: str, compress: bool, flush_period: float = 0.5) -> dict:
    """Write N samples of two contract topics through a BagRecorder; returns the values."""
    rng = np.random.default_rng(1)
    t = np.arange(N, dtype=np.int64) * 1_000_000
    values = {tp: rng.normal(size=(N, len(names))) for tp, names in TOPICS.items()}
    raws = {tp: JointStateCodec(names).encode(t, values[tp]) for tp, names in TOPICS.items()}
    rec = BagRecorder(path, storage=storage, compress=compress, flush_period=flush_period)
    for tp in TOPICS:
        rec.add(tp, topics.JOINT_STATE)
    for k in range(N):
        for tp in TOPICS:
            rec.write(tp, int(t[k]), raws[tp][k])
    assert rec.close() == {tp: N for tp in TOPICS}
    return values


@pytest.mark.parametrize(("storage", "compress"),
                         [("mcap", True), ("mcap", False), ("sqlite3", False)])
def test_round_trip(tmp_path: Path, storage: str, compress: bool) -> None:
    """What the recorder writes reads back unchanged, for both storages, zstd on and off."""
    bag = tmp_path / "run.bag"
    values = _write(bag, storage=storage, compress=compress)
    run = read_run(bag)
    for tp in TOPICS:
        s = run.topic(tp)
        np.testing.assert_array_equal(s.values, values[tp])
        np.testing.assert_array_equal(s.t_ns, np.arange(N) * 1_000_000)
    info = bag_info(bag)
    assert info["storage"] == storage
    assert {t["name"]: t["count"] for t in info["topics"]} == {tp: N for tp in TOPICS}
    assert info["duration_s"] == pytest.approx((N - 1) * 1e-3)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for entry in meta["topics_with_message_count"]:
        assert entry["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert not needs_repair(bag)


def test_info_json_cli(tmp_path: Path) -> None:
    """``bag info --json`` gives duration_s and topics with types and counts."""
    bag = tmp_path / "run.bag"
    _write(bag, storage="mcap", compress=True)
    proc = run_cli("bag", "info", str(bag), "--json", check=True)
    doc = json.loads(proc.stdout)
    assert doc["duration_s"] == pytest.approx(0.399)
    assert doc["storage"] == "mcap"
    assert {t["name"]: (t["type"], t["count"]) for t in doc["topics"]} == {
        tp: (topics.JOINT_STATE, N) for tp in TOPICS}
    text = run_cli("bag", "info", str(bag), check=True).stdout
    assert "Duration:" in text and topics.MEASUREMENT in text


_KILLED_WRITER = """
import sys, time, numpy as np
from twomass_bags.writer import BagRecorder
from twomass_bags.codec import JointStateCodec
rec = BagRecorder(sys.argv[1], storage=sys.argv[2], compress=True, flush_period=0.2)
rec.add('/twomass/measurement', 'sensor_msgs/msg/JointState')
codec = JointStateCodec(('w1', 'w2', 'me'))
k = 0
while True:
    rec.write('/twomass/measurement', k * 1_000_000, codec.encode_one(k * 1_000_000, (k, 0.0, 0.0)))
    if k == 300:
        rec.flush()  # what the period does; makes the bound below exact
        print('written', flush=True)
    k += 1
    time.sleep(0.001)
"""


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_killed_writer_is_repaired(tmp_path: Path, storage: str) -> None:
    """A writer killed with SIGKILL leaves a bag that repair makes complete and readable."""
    bag = tmp_path / "killed.bag"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(bag), storage],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "written"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (bag / "metadata.yaml").exists()
    assert needs_repair(bag)
    broken = run_cli("bag", "info", str(bag))
    assert broken.returncode == 2 and "repair" in broken.stderr
    fixed = run_cli("bag", "repair", str(bag), check=True)
    assert "recovered" in fixed.stdout
    s = read_run(bag).topic(topics.MEASUREMENT)
    k = s["w1"]
    assert len(k) >= 301  # everything up to the last flush is kept
    np.testing.assert_array_equal(k, np.arange(len(k)))
    assert (tmp_path / "killed.bag.damaged").is_dir()
    assert run_cli("bag", "repair", str(bag), check=True).stdout.endswith(
        "nothing to repair\n")


def test_unwritable_folder(tmp_path: Path) -> None:
    """An output folder that cannot be written is one BagError, not a hang."""
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user that can write anywhere")
        with pytest.raises(BagError, match="not writable"):
            BagRecorder(ro / "x.bag")
    finally:
        os.chmod(ro, 0o700)


def test_full_disk_is_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A write that fails with ENOSPC is a BagError naming the full disk."""
    import errno

    rec = BagRecorder(tmp_path / "full.bag", flush_period=1e-9)
    rec.add(topics.MEASUREMENT, topics.JOINT_STATE)

    def no_space(*_a: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_space)
    raw = JointStateCodec(topics.MEASUREMENT_NAMES).encode_one(0, (0.0, 0.0, 0.0))
    with pytest.raises(BagError, match="disk is full"):
        rec.write(topics.MEASUREMENT, 0, raw)
    with pytest.raises(BagError, match="disk is full"):
        rec.close()


def _one_line_error(*args: str) -> str:
    proc = run_cli(*args)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twomass: error: ")
    return lines[0]


def test_bad_inputs_are_one_line(tmp_path: Path) -> None:
    """Corrupt, truncated, non-bag and missing-topic inputs: one line, exit code 2."""
    good = tmp_path / "good.bag"
    _write(good, storage="mcap", compress=True)
    # truncated: the MCAP file cut in half under an intact metadata.yaml
    cut = tmp_path / "cut.bag"
    shutil.copytree(good, cut)
    f = next(cut.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    # corrupt: garbage in place of the storage file
    bad = tmp_path / "bad.bag"
    shutil.copytree(good, bad)
    next(bad.glob("*.mcap")).write_bytes(b"\x00garbage" * 100)
    notbag = tmp_path / "notes.txt"
    notbag.write_text("hello")
    for path in (cut, bad):
        assert str(path) in _one_line_error("bag", "export", str(path), "--csv",
                                            str(tmp_path / "o.csv"))
        _one_line_error("bag", "info", str(path))
    assert "not a rosbag2 bag" in _one_line_error("bag", "info", str(notbag))
    assert "does not exist" in _one_line_error("bag", "info", str(tmp_path / "nope"))
    assert "not a rosbag2 bag" in _one_line_error("bag", "repair", str(tmp_path))
    line = _one_line_error("bag", "export", str(good), "--csv", str(tmp_path / "o.csv"))
    assert "missing topic" in line
    line = _one_line_error("bag", "play", str(good), "--topics", "/nope", "--wait", "0")
    assert "missing topic /nope" in line


REFERENCE = Path(__file__).resolve().parents[2] / "bags"


def test_reference_bags(tmp_path: Path) -> None:
    """The committed reference bags open; the killed one is repaired to a readable bag."""
    run = read_run(REFERENCE / "step_kalman.bag")
    assert len(run.topic(topics.MEASUREMENT)) == 1000
    assert run.estimators == ["kalman"]
    assert bag_info(REFERENCE / "testing_rig.bag")["duration_s"] == pytest.approx(9.999)
    killed = tmp_path / "killed.bag"
    shutil.copytree(REFERENCE / "killed_recorder.bag", killed)
    assert needs_repair(killed)
    run_cli("bag", "repair", str(killed), check=True)
    assert len(read_run(killed).topic(topics.MEASUREMENT)) > 500
