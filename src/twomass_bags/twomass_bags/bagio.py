"""Run bags: write the contract's topics into rosbag2 and read them back as numpy arrays.

The simulator, training, evaluation, export, the player and the tests read and write
run bags through it, whatever made the bag. The other modules of this package write
(``writer`` for the recorder, ``mcapbulk`` in bulk), inspect (``info``, ``health``) and
mend (``salvage``, ``repair``) bag files.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
from rosbags.interfaces import Connection
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.rosbag2.errors import WriterError

from twomass_bags import mcapbulk
from twomass_bags.codec import JointStateCodec, string_cdr, typestore
from twomass_bags.msgdefs import MSGDEFS
from twomass_common import topics
from twomass_common.errors import BagError
from twomass_common.files import os_reason, refuse_existing

__all__ = ["RunData", "RunWriter", "Series", "TolerantReader", "open_tolerant", "read_events",
           "read_run", "sample_table"]

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
RUN_INFO_KEY = "twomass.run_info"
# run_info "source" of a measured run brought in by ``twomass bag import`` (no true state).
IMPORT_SOURCE = "import"


def _taken(path: Path) -> BagError:
    """The bag folder was made by another command between our check and our mkdir."""
    return BagError(f"output bag '{path}' already exists (another command created it at the "
                    "same moment; choose another output name)")


class RunWriter:
    """A rosbag2 writer that keeps what it wrote: on any error it closes, never aborts."""

    def __init__(self, path: str | Path, *, storage: str = "mcap", compress: bool = True) -> None:
        """Create the bag folder ``path``, which must not exist yet."""
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f"unknown storage {storage!r} (expected one of: "
                           f"{', '.join(STORAGES)})")
        if not str(path):
            raise BagError("output bag '': expected a folder name")
        refuse_existing(path, "output bag", error=BagError,
                        hint="choose another output name or delete that bag")
        parent = self.path.parent
        if not parent.is_dir():
            raise BagError(f"output bag '{self.path}': folder '{parent}' does not exist")
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        except WriterError:
            raise _taken(self.path) from None
        if compress:
            # Chunk compression inside MCAP; sqlite3 has only per-file compression.
            mode = CompressionMode.STORAGE if storage == "mcap" else CompressionMode.FILE
            self._writer.set_compression(mode, CompressionFormat.ZSTD)
        self._conns: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        try:
            self._writer.open()
        except WriterError:
            raise _taken(self.path) from None
        except OSError as exc:
            raise BagError(f"output bag '{self.path}': cannot write ({os_reason(exc)})") \
                from None
        mcapbulk.install_crc(self._writer)

    def add(self, topic: str, msgtype: str, *, qos: Sequence[Any] = ()) -> None:
        """Declare a topic before its first message."""
        if topic not in self._conns:
            if msgtype in MSGDEFS:
                msgdef, rihs01 = MSGDEFS[msgtype]
                conn = self._writer.add_connection(topic, msgtype, msgdef=msgdef,
                                                   rihs01=rihs01, offered_qos_profiles=qos)
            else:
                conn = self._writer.add_connection(topic, msgtype, typestore=typestore(),
                                                   offered_qos_profiles=qos)
            self._conns[topic] = conn
            self.counts[topic] = 0

    def write(self, topic: str, t_ns: int, raw: bytes) -> None:
        """Write one serialised message with receive/log time ``t_ns``."""
        self._writer.write(self._conns[topic], int(t_ns), raw)
        self.counts[topic] += 1

    def write_many(self, topic: str, t_ns: Iterable[int], raws: Iterable[bytes]) -> None:
        """Write a run of messages of one topic."""
        conn, w = self._conns[topic], self._writer.write
        n = 0
        for t, raw in zip(t_ns, raws, strict=True):
            w(conn, int(t), raw)
            n += 1
        self.counts[topic] += n

    def write_samples(self, names: Sequence[str], t_ns: np.ndarray,
                      rows: Sequence[np.ndarray]) -> None:
        """Write sample k of every topic in ``names`` at ``t_ns[k]``, in time order.

        ``rows[i]`` holds topic i's messages, one a row ([n, size] uint8, as
        ``JointStateCodec.encode_rows`` gives): the simulator's path for whole runs.
        """
        conns = [self._conns[t] for t in names]
        if mcapbulk.supported(self._writer):
            mcapbulk.write_samples(self._writer, conns, t_ns, rows)
        else:
            write = self._writer.write
            for k, t in enumerate(t_ns.tolist()):
                for conn, r in zip(conns, rows, strict=True):
                    write(conn, t, r[k].tobytes())
        for t in names:
            self.counts[t] += int(t_ns.size)

    def set_run_info(self, info: dict[str, Any]) -> None:
        """Keep what made the run in the bag's metadata as well as on its topic."""
        self._writer.set_custom_data(RUN_INFO_KEY, json.dumps(info, sort_keys=True))

    def close(self) -> None:
        """Finish the bag (metadata.yaml included)."""
        self._writer.close()

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def string_message(text: str) -> bytes:
    """CDR bytes of a std_msgs/String."""
    return string_cdr(text)


@dataclass
class Series:
    """One JointState topic of a run: stamps, named columns, frame ids."""

    names: tuple[str, ...]
    t_ns: np.ndarray  # int64, header stamps
    values: np.ndarray  # [N, len(names)], p.u.
    frame_ids: list[str] = field(default_factory=list)

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``name``."""
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise BagError(f"signal {name!r} not in this topic (has: "
                           f"{', '.join(self.names)})") from None

    def __len__(self) -> int:
        return int(self.t_ns.size)


@dataclass
class RunData:
    """Everything the contract's topics hold in one bag."""

    path: Path
    info: dict[str, Any]
    series: dict[str, Series]
    counts: dict[str, int]
    types: dict[str, str]

    def topic(self, name: str) -> Series:
        """The series of topic ``name``; a missing topic is a BagError naming it."""
        if name not in self.series:
            raise BagError(f"bag '{self.path}': missing topic {name} (has: "
                           f"{', '.join(sorted(self.series)) or 'none'})")
        return self.series[name]

    @property
    def estimators(self) -> list[str]:
        """Names of the estimators whose estimate topics are in the bag."""
        return sorted(n for t in self.series if (n := topics.estimator_of(t)) is not None)


def _decode_joint_states(raws: list[bytes]) -> Series:
    """Decode a topic's JointStates, fast where the layout repeats (it always does here)."""
    ts = typestore()
    n = len(raws)
    first: Any = ts.deserialize_cdr(raws[0], topics.JOINT_STATE)
    names = tuple(first.name)
    t_ns = np.empty(n, dtype=np.int64)
    vals = np.full((n, len(names)), np.nan)
    frames: list[str] = [""] * n
    codecs: dict[int, JointStateCodec] = {}
    slow: list[int] = []
    groups: dict[int, list[int]] = {}
    for i, raw in enumerate(raws):
        groups.setdefault(len(raw), []).append(i)
    for size, idx in groups.items():
        msg: Any = ts.deserialize_cdr(raws[idx[0]], topics.JOINT_STATE)
        if tuple(msg.name) != names or len(msg.position) != len(names):
            slow += idx
            continue
        codec = codecs.setdefault(size, JointStateCodec(names, msg.header.frame_id))
        fast = [i for i in idx if codec.matches(raws[i])]
        slow += [i for i in idx if not codec.matches(raws[i])]
        if fast:
            t, v = codec.decode([raws[i] for i in fast])
            t_ns[fast] = t
            vals[fast] = v
            for i in fast:
                frames[i] = codec.frame_id
    for i in slow:
        msg = ts.deserialize_cdr(raws[i], topics.JOINT_STATE)
        if tuple(msg.name) != names:
            raise BagError(f"JointState names changed within a topic: {list(msg.name)}")
        t_ns[i] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        vals[i] = msg.position
        frames[i] = msg.header.frame_id
    return Series(names, t_ns, vals, frames)


def open_reader(path: str | Path) -> Reader:
    """Open a rosbag2 bag with rosbags; anything wrong is one BagError line."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"bag '{p}' does not exist")
    if p.is_dir() and not (p / "metadata.yaml").exists():
        raise BagError(f"'{p}' is not a rosbag2 bag: no metadata.yaml (a bag left by a "
                       "killed recorder can be mended with 'twomass bag repair')")
    if not p.is_dir():
        raise BagError(f"'{p}' is not a rosbag2 bag: expected a bag folder")
    try:
        reader = Reader(p)
        reader.open()
    except Exception as exc:  # rosbags raises several types for damaged files
        raise BagError(f"bag '{p}' is unreadable: {_first_line(exc)}") from None
    return reader


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """The JSON records of /twomass/events in a bag, in order (docs/topics.md)."""
    reader = open_reader(path)
    try:
        conns = [c for c in reader.connections if c.topic == topics.EVENTS]
        out = []
        for _, _, raw in reader.messages(connections=conns):
            text = cast(Any, typestore().deserialize_cdr(raw, topics.STRING)).data
            try:
                record = json.loads(text)
            except ValueError:
                raise BagError(f"bag '{path}': an event on {topics.EVENTS} is not JSON: "
                               f"{text[:60]!r}") from None
            out.append(record)
        return out
    finally:
        reader.close()


@dataclass(frozen=True)
class _Ext:
    serialization_format: str
    offered_qos_profiles: list[Any]


@dataclass(frozen=True)
class _Conn:
    """The part of a rosbags connection that readers of a salvaged bag use."""

    id: int
    topic: str
    msgtype: str
    ext: _Ext


class TolerantReader:
    """A reader that gets every intact message of an MCAP bag, whatever is damaged.

    The same ``connections`` / ``messages(connections=...)`` / ``close()`` as a rosbags
    reader; ``damage`` lists, one line each, what could not be read (empty: nothing).
    """

    def __init__(self, path: Path, file: Path) -> None:
        """Scan ``file`` (the .mcap of bag ``path``) once for its channels and damage."""
        from rosbags.rosbag2.metadata import parse_qos

        from twomass_bags.health import inspect
        from twomass_bags.salvage import McapScan

        self.path, self.file = path, file
        health = inspect(path)
        self.damage = health.damage_lines() + [
            p for p in health.problems if "damaged at bytes" not in p]
        scan = McapScan(file)
        for _ in scan.messages():
            pass
        conns = []
        for ch in sorted(scan.channels.values(), key=lambda c: c.id):
            schema = scan.schemas.get(ch.schema_id)
            if schema is None:
                continue
            qos = ch.metadata.get("offered_qos_profiles", "")
            try:
                profiles = list(parse_qos(qos)) if qos else []
            except Exception:  # unparsable QoS text: the defaults
                profiles = []
            conns.append(_Conn(ch.id, ch.topic, schema.name,
                               _Ext(ch.message_encoding or "cdr", profiles)))
        self.connections = conns

    def messages(self, connections: Sequence[Any] | None = None, *, since: int | None = None,
                 until: int | None = None) -> Iterable[tuple[Any, int, bytes]]:
        """(connection, log time, bytes) of the intact messages in [since, until), file order."""
        from twomass_bags.salvage import McapScan

        by_id = {c.id: c for c in (connections if connections is not None
                                   else self.connections)}
        for cid, t, data in McapScan(self.file).messages():
            conn = by_id.get(cid)
            if conn is not None and (since is None or t >= since) and (until is None
                                                                       or t < until):
                yield conn, t, data

    def stretches(self, topic: str = topics.MEASUREMENT) -> list[_Window]:
        """The bag cut where samples of ``topic`` are missing: one reader per unbroken run.

        A step of the log time more than 1.5 times the usual sample period is a gap; an
        intact bag is one stretch.
        """
        ids = {c.id for c in self.connections if c.topic == topic}
        t = np.array([m for _c, m, _d in self.messages([c for c in self.connections
                                                        if c.id in ids])], dtype=np.int64)
        if t.size < 3:
            return [_Window(self, None, None)]
        dt = np.diff(t)
        cut = np.flatnonzero(dt > 1.5 * np.median(dt)) + 1
        starts = [None, *t[cut].tolist()]
        ends = [*t[cut].tolist(), None]
        return [_Window(self, a, b) for a, b in zip(starts, ends, strict=True)]

    def close(self) -> None:
        """Nothing to release (each pass opens and closes the file)."""


class _Window:
    """The messages of a TolerantReader within [since, until) of log time."""

    def __init__(self, reader: TolerantReader, since: int | None, until: int | None) -> None:
        self.reader, self.since, self.until = reader, since, until

    def messages(self, connections: Sequence[Any] | None = None
                 ) -> Iterable[tuple[Any, int, bytes]]:
        """As ``TolerantReader.messages``, limited to this stretch."""
        return self.reader.messages(connections, since=self.since, until=self.until)


def open_tolerant(path: str | Path) -> Any:
    """A reader of every intact message: ``TolerantReader`` for MCAP, rosbags for sqlite3."""
    from twomass_bags.health import storage_file

    p = Path(path)
    storage, file = storage_file(p)
    if storage != "mcap":
        return open_reader(p)
    return TolerantReader(p, file)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def read_run(path: str | Path, *, topic_names: Sequence[str] | None = None) -> RunData:
    """Read a run bag (or the given topics of it) into numpy arrays."""
    p = Path(path)
    reader = open_reader(p)
    raws: dict[str, list[bytes]] = {}
    types: dict[str, str] = {}
    info: dict[str, Any] = {}
    try:
        conns = [c for c in reader.connections
                 if topic_names is None or c.topic in topic_names or c.topic == topics.RUN_INFO]
        for c in conns:
            types[c.topic] = c.msgtype
        for conn, _t, raw in reader.messages(connections=conns):
            raws.setdefault(conn.topic, []).append(bytes(raw))
        text = None
    except Exception as exc:
        raise BagError(f"bag '{p}' is unreadable: {_first_line(exc)} ('twomass bag repair "
                       f"{p}' rebuilds it from its intact parts)") from None
    finally:
        reader.close()
    series: dict[str, Series] = {}
    ts = typestore()
    for topic, msgs in raws.items():
        if types[topic] == topics.JOINT_STATE:
            series[topic] = _decode_joint_states(msgs)
        elif topic == topics.RUN_INFO and types[topic] == topics.STRING:
            text = cast(Any, ts.deserialize_cdr(msgs[-1], topics.STRING)).data
    if text:
        try:
            info = json.loads(text)
        except json.JSONDecodeError:
            raise BagError(f"bag '{p}': run_info is not valid JSON") from None
    return RunData(p, info, series, {t: len(m) for t, m in raws.items()}, types)


def _checked(run: RunData, topic: str) -> Series:
    """A sample topic in stamp order; repeated stamps or non-finite values are a BagError.

    One message per sample and stamp is the contract; a stamp that repeats means two
    runs were mixed into one bag, and matching by stamp would pair samples of different
    runs. Neither the simulator nor the graph publishes a non-finite value (nodes end
    instead), so a NaN or inf in a bag is damage, never a missing sample.
    """
    s = run.topic(topic)
    if s.t_ns.size > 1 and not bool(np.all(np.diff(s.t_ns) > 0)):
        order = np.argsort(s.t_ns, kind="stable")
        t = s.t_ns[order]
        rep = np.flatnonzero(np.diff(t) == 0)
        if rep.size:
            raise BagError(f"bag '{run.path}': {topic} repeats stamp t = {t[rep[0]] / 1e9:.6f} s "
                           f"({rep.size} repeated stamps; two runs in one bag?); expected one "
                           "message per sample")
        s = Series(s.names, t, s.values[order],
                   [s.frame_ids[i] for i in order.tolist()] if s.frame_ids else [])
        run.series[topic] = s
    bad = ~np.isfinite(s.values)
    if bool(bad.any()):
        k, j = (int(v[0]) for v in np.nonzero(bad))
        raise BagError(f"bag '{run.path}': {topic} field {s.names[j]} is {s.values[k, j]} at "
                       f"t = {s.t_ns[k] / 1e9:.6f} s (expected finite values: the simulator "
                       "and the graph never publish non-finite ones)")
    return s


def sample_table(run: RunData) -> dict[str, Any]:
    """One row per control sample, per unit, t in s: the columns of ``twomass bag export``.

    Rows are the samples of the true-state topic; other topics are matched by stamp,
    and a sample a topic lacks is NaN there (a gap is visible, never filled in). Repeated
    stamps and non-finite values in the bag are refused (``_checked``).

    A measured run (``twomass bag import``) has no true state: its rows are the
    measurement's samples, the measured w1, w2, me stand for the true ones, ms is NaN,
    mL is the imported load torque (NaN without one), and a signal or topic the file
    did not have is NaN.
    """
    measured = run.info.get("source") == IMPORT_SOURCE
    state = _checked(run, topics.MEASUREMENT if measured else topics.STATE)
    t_ns = state.t_ns
    cols: dict[str, Any] = {"t": t_ns / 1e9}
    nan = np.full(t_ns.size, np.nan)

    def aligned(series: Series | None, name: str) -> np.ndarray:
        out = np.full(t_ns.size, np.nan)
        if series is None or name not in series.names:
            return out
        idx = np.searchsorted(t_ns, series.t_ns)
        ok = (idx < t_ns.size) & (t_ns[np.minimum(idx, t_ns.size - 1)] == series.t_ns)
        out[idx[ok]] = series[name][ok]
        return out

    def optional(topic: str) -> Series | None:
        return _checked(run, topic) if not measured or topic in run.series else None

    ref = optional(topics.REFERENCE)
    meas = _checked(run, topics.MEASUREMENT)
    cmd = optional(topics.COMMAND)
    cols["w_ref"] = aligned(ref, "w_ref")
    if measured:
        cols["mL"] = aligned(optional(topics.LOAD), "mL")
        for name in ("w1", "w2", "ms", "me"):
            cols[name] = aligned(meas, name) if name != "ms" else nan
    else:
        cols["mL"] = state["mL"]
        for name in ("w1", "w2", "ms", "me"):
            cols[name] = state[name]
    for name in topics.MEASUREMENT_NAMES:
        cols[f"{name}_meas"] = aligned(meas, name)
    cols["me_ref"] = aligned(cmd, "me_ref")
    fb = [""] * t_ns.size
    if cmd is not None:
        idx = np.searchsorted(t_ns, cmd.t_ns)
        for j, i in enumerate(idx):
            if i < t_ns.size and t_ns[i] == cmd.t_ns[j]:
                fb[i] = cmd.frame_ids[j]
    cols["feedback"] = fb
    for name in run.estimators:
        est = _checked(run, topics.estimate_topic(name))
        for sig in topics.ESTIMATE_NAMES:
            cols[f"{name}.{sig}"] = aligned(est, sig)
    return cols
