"""Repair never destroys and salvages every intact record; bounded chunks; honest info."""

from __future__ import annotations

import shutil
from collections import Counter
from collections.abc import Callable
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.rosbag2 import Reader

from tests.conftest import run_cli
from twomass_bags.bagio import RunWriter, string_message
from twomass_bags.codec import JointStateCodec
from twomass_bags.health import inspect
from twomass_bags.repair import needs_repair, plain_read_count, repair
from twomass_common import topics
from twomass_common.errors import BagError

REFERENCE = Path(__file__).resolve().parents[2] / "bags"
N = 3500  # samples at 1 ms: four chunks of at most 1 s


def _run_bag(path: Path, n: int = N, *, t0_ns: int = 0) -> None:
    """A small simulated-looking run in the topic contract, written by the bulk path."""
    rng = np.random.default_rng(3)
    t = t0_ns + np.arange(n, dtype=np.int64) * 1_000_000
    blocks = [(topics.REFERENCE, topics.REFERENCE_NAMES), (topics.MEASUREMENT,
                                                           topics.MEASUREMENT_NAMES),
              (topics.STATE, topics.STATE_NAMES), (topics.COMMAND, topics.COMMAND_NAMES)]
    w = RunWriter(path)
    w.add(topics.RUN_INFO, topics.STRING)
    for name, _ in blocks:
        w.add(name, topics.JOINT_STATE)
    w.write(topics.RUN_INFO, t0_ns, string_message('{"source": "test"}'))
    w.write_samples([b[0] for b in blocks], t,
                    [JointStateCodec(cols, "true" if name == topics.COMMAND else "")
                     .encode_rows(t, rng.normal(size=(n, len(cols))))
                     for name, cols in blocks])
    w.close()


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def _messages(bag: Path) -> set[tuple[str, int, bytes]]:
    """Every message of a bag as (topic, log time, bytes), read with rosbags."""
    with Reader(bag) as r:
        return {(c.topic, t, bytes(d)) for c, t, d in r.messages()}


def _chunks(file: Path) -> list[tuple[int, int, set[tuple[int, int, bytes]]]]:
    """(offset, length, messages) of every chunk of an intact MCAP file, read with mcap."""
    data = file.read_bytes()
    with file.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    out = []
    for ci in summary.chunk_indexes:
        rec = data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length]
        chunk = next(r for r in StreamReader(BytesIO(rec), skip_magic=True, emit_chunks=True)
                     .records if isinstance(r, Chunk))
        msgs = {(m.channel_id, m.log_time, bytes(m.data)) for m in breakup_chunk(chunk)
                if isinstance(m, Message)}
        out.append((ci.chunk_start_offset, ci.chunk_length, msgs))
    return out


def _zero(file: Path, at: int, n: int) -> None:
    with file.open("r+b") as fh:
        fh.seek(at)
        fh.write(b"\0" * n)


@pytest.fixture(scope="module")
def step_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``twomass simulate --scenario step`` (4001 messages), made once."""
    out = tmp_path_factory.mktemp("sim") / "good"
    run_cli("simulate", "--scenario", "step", "--out", str(out), check=True)
    return out


def _one_line_error(proc: object) -> str:
    assert proc.returncode == 2, proc.stdout + proc.stderr  # type: ignore[attr-defined]
    err = proc.stderr  # type: ignore[attr-defined]
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twomass: error: "), err
    return str(lines[0])


def test_zeroed_header_no_backup_keeps_every_message(step_bag: Path, tmp_path: Path) -> None:
    """A bag whose first 16 bytes are zero is rebuilt whole, also with --no-backup."""
    original = _messages(step_bag)
    assert len(original) == 4001
    for flags in ((), ("--no-backup",)):
        bag = tmp_path / f"good{len(flags)}"
        shutil.copytree(step_bag, bag)
        _zero(_mcap(bag), 0, 16)
        assert "recovers all 4001 messages" in _one_line_error(run_cli("bag", "info", str(bag)))
        out = run_cli("bag", "repair", str(bag), *flags, check=True).stdout
        assert "4001 messages recovered" in out
        assert _messages(bag) == original
        assert (tmp_path / f"{bag.name}.damaged").exists() == (not flags)


def test_corrupt_only_chunk_keeps_the_original(step_bag: Path, tmp_path: Path) -> None:
    """Nothing intact to recover: repair is an error and leaves the original as it was."""
    bag = tmp_path / "bag"
    shutil.copytree(step_bag, bag)
    _zero(_mcap(bag), 70000, 4096)
    before = _mcap(bag).read_bytes()
    line = _one_line_error(run_cli("bag", "repair", "--no-backup", str(bag)))
    assert "original is kept" in line
    assert _mcap(bag).read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_corrupt_middle_chunk_of_reference_bag(tmp_path: Path) -> None:
    """testing_rig.bag with chunk 2 of 3 damaged: both intact chunks come back exactly."""
    bag = tmp_path / "rig.bag"
    shutil.copytree(REFERENCE / "testing_rig.bag", bag)
    chunks = _chunks(_mcap(bag))
    assert len(chunks) >= 3
    off, length, _ = chunks[1]
    _zero(_mcap(bag), off + length // 2, 4096)
    original = _messages(REFERENCE / "testing_rig.bag")
    proc = run_cli("bag", "repair", str(bag), check=True)
    assert "lost" in proc.stdout and "damaged: bytes" in proc.stdout
    got = _messages(bag)
    intact = sum(len(m) for i, (_o, _n, m) in enumerate(chunks) if i != 1)
    assert len(got) == intact and got <= original
    assert max(t for _tp, t, _d in got) > 9e9  # the third chunk is there (to t = 10 s)


def test_bulk_writer_closes_bounded_chunks_with_crc(tmp_path: Path) -> None:
    """write_samples closes a chunk per second of samples (<= 1 MiB), each with a CRC."""
    bag = tmp_path / "run"
    _run_bag(bag)
    with _mcap(bag).open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    idx = summary.chunk_indexes
    assert len(idx) == 4
    for ci in idx:
        assert ci.message_end_time - ci.message_start_time < 1_000_000_000
        assert ci.uncompressed_size <= 1 << 20
    with _mcap(bag).open("rb") as fh:
        chunks = [r for r in StreamReader(fh, emit_chunks=True).records if isinstance(r, Chunk)]
    assert all(c.uncompressed_crc != 0 for c in chunks)
    for c in chunks:
        breakup_chunk(c, validate_crc=True)  # raises on a wrong CRC


def test_info_checks_counts_and_points_to_repair(tmp_path: Path) -> None:
    """Counts in metadata.yaml that the file does not hold: info says so, repair mends it."""
    bag = tmp_path / "run"
    _run_bag(bag, 1200)
    meta_file = bag / "metadata.yaml"
    meta = yaml.safe_load(meta_file.read_text())
    for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        t["message_count"] += 7
    meta["rosbag2_bagfile_information"]["message_count"] += 35
    meta_file.write_text(yaml.safe_dump(meta))
    line = _one_line_error(run_cli("bag", "info", str(bag)))
    assert "metadata.yaml says" in line and "recovers all 4801 messages" in line
    assert needs_repair(bag)
    run_cli("bag", "repair", str(bag), check=True)
    doc = yaml.safe_load(run_cli("bag", "info", "--json", str(bag), check=True).stdout)
    assert doc["messages"] == 4801
    assert not needs_repair(bag)


def test_repaired_bag_has_a_plain_file_name(tmp_path: Path) -> None:
    """The repaired storage file is named after the bag; no '.repairing' is left anywhere."""
    bag = tmp_path / "run"
    _run_bag(bag, 500)
    (bag / "metadata.yaml").unlink()
    run_cli("bag", "repair", str(bag), check=True)
    names = [p.name for p in tmp_path.rglob("*")]
    assert not [n for n in names if "repairing" in n]
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run.mcap"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["run.mcap"]
    assert meta["custom_data"]["twomass.run_info"] == '{"source": "test"}'


def _bag_with(tmp_path: Path, name: str, edit: Callable[[dict[str, np.ndarray]], None]) -> Path:
    """A run bag whose state values went through ``edit`` before writing."""
    n = 50
    t = np.arange(n, dtype=np.int64) * 1_000_000
    vals = {tp: np.zeros((n, len(cols))) for tp, cols in (
        (topics.REFERENCE, topics.REFERENCE_NAMES), (topics.MEASUREMENT,
                                                     topics.MEASUREMENT_NAMES),
        (topics.STATE, topics.STATE_NAMES), (topics.COMMAND, topics.COMMAND_NAMES))}
    edit(vals)
    names = {topics.REFERENCE: topics.REFERENCE_NAMES, topics.MEASUREMENT:
             topics.MEASUREMENT_NAMES, topics.STATE: topics.STATE_NAMES,
             topics.COMMAND: topics.COMMAND_NAMES}
    bag = tmp_path / name
    w = RunWriter(bag)
    for tp in vals:
        w.add(tp, topics.JOINT_STATE)
    w.write_samples(list(vals), t, [JointStateCodec(names[tp]).encode_rows(t, v)
                                    for tp, v in vals.items()])
    w.close()
    return bag


def test_export_refuses_nan_and_leaves_no_file(tmp_path: Path) -> None:
    """A NaN in the bag is one line naming topic, field and time; no CSV is left."""
    def nan_w2(v: dict[str, np.ndarray]) -> None:
        v[topics.STATE][17, topics.STATE_NAMES.index("w2")] = np.nan

    bag = _bag_with(tmp_path, "nan", nan_w2)
    out = tmp_path / "o.csv"
    line = _one_line_error(run_cli("bag", "export", str(bag), "--csv", str(out)))
    assert topics.STATE in line and "w2" in line and "nan" in line and "0.017" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nan"]


def test_export_full_disk_is_one_error_and_no_csv(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """ENOSPC while writing the CSV: a BagError naming the full disk, no partial file."""
    import errno
    import os

    from twomass_bags.export import export_csv

    bag = _bag_with(tmp_path, "ok", lambda v: None)
    out = tmp_path / "o.csv"
    out.write_text("older export\n")

    def no_space(*_a: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_space)
    with pytest.raises(BagError, match="disk is full"):
        export_csv(bag, out, force=True)  # replacing the older export
    assert out.read_text() == "older export\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.csv", "ok"]
    monkeypatch.undo()
    assert export_csv(bag, out, force=True) == 50


def test_two_runs_in_one_bag_are_refused(tmp_path: Path) -> None:
    """Repeated stamps on a sample topic: export and the sample table refuse the bag."""
    from twomass_bags.bagio import read_run, sample_table

    bag = tmp_path / "mixed"
    codec = JointStateCodec(topics.STATE_NAMES)
    w = RunWriter(bag)
    for tp, cols in ((topics.REFERENCE, topics.REFERENCE_NAMES), (topics.MEASUREMENT,
                     topics.MEASUREMENT_NAMES), (topics.STATE, topics.STATE_NAMES),
                     (topics.COMMAND, topics.COMMAND_NAMES)):
        w.add(tp, topics.JOINT_STATE)
        for _run in range(2):  # the same stamps twice: two runs recorded into one bag
            c = codec if tp == topics.STATE else JointStateCodec(cols)
            for k in range(20):
                w.write(tp, k * 1_000_000, c.encode_one(k * 1_000_000, [0.0] * len(cols)))
    w.close()
    line = _one_line_error(run_cli("bag", "export", str(bag), "--csv",
                                   str(tmp_path / "o.csv")))
    assert "repeats stamp" in line and "t = 0.000000 s" in line
    with pytest.raises(BagError, match="repeats stamp"):
        sample_table(read_run(bag))
    assert not (tmp_path / "o.csv").exists()


def test_repair_without_metadata_or_with_corrupt_metadata(tmp_path: Path) -> None:
    """Missing or corrupt metadata.yaml: every message comes back from the MCAP file."""
    src = tmp_path / "src"
    _run_bag(src, 1500)
    original = _messages(src)
    for name, edit in (("missing", lambda p: p.unlink()),
                       ("corrupt", lambda p: p.write_text("rosbag2_bagfile_information: [\n"))):
        bag = tmp_path / name
        shutil.copytree(src, bag)
        edit(bag / "metadata.yaml")
        assert "repair" in _one_line_error(run_cli("bag", "info", str(bag)))
        run_cli("bag", "repair", str(bag), check=True)
        assert _messages(bag) == original


def test_garbage_is_never_replaced(tmp_path: Path) -> None:
    """A storage file with no intact record: the original stays, exit code 2."""
    bag = tmp_path / "run"
    _run_bag(bag, 200)
    _mcap(bag).write_bytes(b"\x00garbage" * 100)
    _one_line_error(run_cli("bag", "repair", "--no-backup", str(bag)))
    assert _mcap(bag).read_bytes() == b"\x00garbage" * 100


# -- fuzz -------------------------------------------------------------------------------

def _variants(bag: Path, chunks: list[tuple[int, int, set]]) -> dict[str, tuple[
        Callable[[Path], None], list[tuple[int, int]]]]:
    """Damage name -> (how to apply it to a bag copy, the byte ranges it destroys)."""
    size = _mcap(bag).stat().st_size
    mid = [o + n // 2 for o, n, _ in chunks]
    out: dict[str, tuple[Callable[[Path], None], list[tuple[int, int]]]] = {}

    def cut(at: int) -> Callable[[Path], None]:
        def apply(b: Path) -> None:
            f = _mcap(b)
            f.write_bytes(f.read_bytes()[:at])
        return apply

    def zero(*ranges: tuple[int, int]) -> Callable[[Path], None]:
        def apply(b: Path) -> None:
            for a, n in ranges:
                _zero(_mcap(b), a, n)
        return apply

    for frac in (0.2, 0.45, 0.7, 0.93):
        at = int(size * frac)
        out[f"cut at {frac}"] = (cut(at), [(at, size)])
    out["cut before footer"] = (cut(size - 30), [(size - 30, size)])
    out["cut in a chunk header"] = (cut(chunks[2][0] + 20), [(chunks[2][0] + 20, size)])
    out["zeroed header"] = (zero((0, 16)), [(0, 16)])
    out["zeroed bytes in chunk 2"] = (zero((mid[1], 4096)), [(mid[1], mid[1] + 4096)])
    out["zeroed bytes in chunks 1 and 3"] = (zero((mid[0], 4096), (mid[2], 4096)),
                                             [(mid[0], mid[0] + 4096), (mid[2], mid[2] + 4096)])
    out["zeroed chunk 2 header"] = (zero((chunks[1][0], 64)),
                                    [(chunks[1][0], chunks[1][0] + 64)])
    out["missing metadata.yaml"] = (lambda b: (b / "metadata.yaml").unlink(), [])
    out["corrupt metadata.yaml"] = (
        lambda b: (b / "metadata.yaml").write_bytes(b"\x00\xff: ]["), [])

    def killed(b: Path) -> None:
        (b / "metadata.yaml").unlink()
        cut(int(size * 0.6))(b)
    out["killed recorder"] = (killed, [(int(size * 0.6), size)])
    return out


def test_fuzz_repair_recovers_every_intact_chunk(tmp_path: Path) -> None:
    """Over damaged variants of a four-chunk bag, repair keeps every intact chunk's messages,
    never fewer than a plain read gets, and never a message the original did not hold."""
    src = tmp_path / "src"
    _run_bag(src)
    chunks = _chunks(_mcap(src))
    assert len(chunks) == 4
    original = _messages(src)
    for name, (apply, destroyed) in _variants(src, chunks).items():
        bag = tmp_path / name.replace(" ", "_")
        shutil.copytree(src, bag)
        apply(bag)
        plain = plain_read_count(bag)
        expected = inspect(bag).expected  # the counts the damaged bag still tells
        intact = sum(len(m) for o, n, m in chunks
                     if not any(a < o + n and o < b for a, b in destroyed))
        try:
            rep = repair(bag)
        except BagError as exc:
            raise AssertionError(f"{name}: {exc}") from None
        got = _messages(bag)
        assert got <= original, name
        assert len(got) >= intact, f"{name}: {len(got)} < {intact} of intact chunks"
        assert len(got) >= plain, f"{name}: {len(got)} < plain read {plain}"
        assert sum(rep.counts.values()) == len(got), name
        assert rep.plain == plain, name
        if expected is None:
            # Neither metadata.yaml nor the MCAP summary survived: no count says what is gone.
            assert name == "killed recorder" and not rep.lost, name
        else:
            # Every missing message is reported lost, on its own topic.
            had, have = Counter(t for t, _, _ in original), Counter(t for t, _, _ in got)
            assert rep.lost == {t: n - have[t] for t, n in had.items() if n > have[t]}, name
            assert len(got) + sum(rep.lost.values()) == len(original), name
        assert not inspect(bag).problems, name
        assert (tmp_path / f"{bag.name}.damaged").is_dir(), name


def test_replay_reader_reads_past_a_corrupt_chunk(tmp_path: Path) -> None:
    """The reader behind ``bag replay`` yields every intact message and cuts at the gap."""
    from twomass_bags.bagio import open_tolerant

    bag = tmp_path / "run"
    _run_bag(bag)
    original = _messages(bag)
    off, length, lost = _chunks(_mcap(bag))[1]
    _zero(_mcap(bag), off + length // 2, 4096)
    reader = open_tolerant(bag)
    assert reader.damage and "corrupt chunk" in reader.damage[0]
    got = {(c.topic, t, bytes(d)) for c, t, d in reader.messages()}
    assert got <= original and len(got) == len(original) - len(lost)
    parts = reader.stretches()
    assert len(parts) == 2
    meas = [c for c in reader.connections if c.topic == topics.MEASUREMENT]
    first = [t for _c, t, _d in parts[0].messages(meas)]
    second = [t for _c, t, _d in parts[1].messages(meas)]
    assert first[-1] == 999_000_000 and second[0] == 2_000_000_000
    assert len(first) + len(second) == N - 1000
