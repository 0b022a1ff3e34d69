"""The fixed-layout codec, the bulk MCAP path and the stored message definitions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from twomass_bags.bagio import RunWriter, read_run
from twomass_bags.codec import JointStateCodec, string_cdr, typestore
from twomass_bags.msgdefs import MSGDEFS
from twomass_common import topics


@pytest.mark.parametrize(("names", "frame"), [
    (("w_ref",), ""),
    (("me_ref", "w2_fb", "ms_fb"), "nn_ff_opt"),
    (("w1", "w2", "ms", "mSD", "me", "mL"), "x"),
])
def test_codec_bytes_equal_rosbags(names: tuple[str, ...], frame: str) -> None:
    """The template codec gives exactly rosbags' CDR, and decodes it back."""
    ts = typestore()
    js, hdr, tm = (ts.types[t] for t in (topics.JOINT_STATE, "std_msgs/msg/Header",
                                         "builtin_interfaces/msg/Time"))
    codec = JointStateCodec(names, frame)
    vals = np.arange(len(names), dtype=float) * 0.1 - 0.05
    stamp = 12_345_678_901
    msg = js(header=hdr(stamp=tm(sec=12, nanosec=345_678_901), frame_id=frame),
             name=list(names), position=vals, velocity=np.empty(0), effort=np.empty(0))
    ref = bytes(ts.serialize_cdr(msg, topics.JOINT_STATE))
    assert codec.encode_one(stamp, list(vals)) == ref
    assert codec.encode(np.array([stamp]), vals[None, :])[0] == ref
    t, v = codec.decode([ref])
    assert t[0] == stamp and np.array_equal(v[0], vals)


def test_string_cdr_equals_rosbags() -> None:
    """std_msgs/String bytes equal rosbags'."""
    ts = typestore()
    cls = ts.types[topics.STRING]
    for text in ("", "a", "{\"k\": 1}"):
        assert string_cdr(text) == bytes(ts.serialize_cdr(cls(data=text), topics.STRING))


def test_stored_definitions_match_the_typestore() -> None:
    """The constants in msgdefs.py are what rosbags would generate."""
    ts = typestore()
    for msgtype, (msgdef, rihs01) in MSGDEFS.items():
        assert ts.generate_msgdef(msgtype, ros_version=2)[0] == msgdef
        assert ts.hash_rihs01(msgtype) == rihs01


@pytest.mark.parametrize(("storage", "compress"), [("mcap", True), ("mcap", False),
                                                   ("sqlite3", False)])
def test_bulk_write_reads_back(tmp_path: Path, storage: str, compress: bool) -> None:
    """write_samples over several chunks reads back in order with rosbags and mcap."""
    n = 30000
    t = np.arange(n, dtype=np.int64) * 1_000_000
    a = JointStateCodec(topics.STATE_NAMES)
    b = JointStateCodec(topics.REFERENCE_NAMES)
    va, vb = np.random.default_rng(0).random((n, 6)), np.arange(n, dtype=float)[:, None]
    out = tmp_path / "bag"
    w = RunWriter(out, storage=storage, compress=compress)
    w.add(topics.STATE, topics.JOINT_STATE)
    w.add(topics.REFERENCE, topics.JOINT_STATE)
    w.write_samples([topics.STATE, topics.REFERENCE], t, [a.encode_rows(t, va),
                                                           b.encode_rows(t, vb)])
    w.close()
    run = read_run(out)
    assert np.array_equal(run.topic(topics.STATE).values, va)
    assert np.array_equal(run.topic(topics.REFERENCE).t_ns, t)
    if storage == "mcap":
        with next(out.glob("*.mcap")).open("rb") as fh:
            reader = make_reader(fh)
            stamps = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
        assert len(stamps) == 2 * n and stamps == sorted(stamps)
