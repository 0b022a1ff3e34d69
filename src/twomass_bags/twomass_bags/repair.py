"""``twomass bag repair``: turn a bag left by a killed recorder into a complete, readable bag.

A killed recorder leaves its storage file without index or footer and no
``metadata.yaml``. Every complete MCAP chunk (the recorder closes one at least every
flush period) and every committed sqlite3 row is read back and written into a fresh
bag in the same storage; the damaged folder is kept next to it as ``BAG.damaged``.
"""

from __future__ import annotations

import shutil
import sqlite3
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Writer
from rosbags.rosbag2.metadata import parse_qos

from twomass_bags.bagio import STORAGES, open_reader
from twomass_bags.codec import typestore
from twomass_common.errors import BagError

__all__ = ["RepairReport", "needs_repair", "repair"]


@dataclass(frozen=True)
class _Topic:
    name: str
    msgtype: str
    msgdef: str
    rihs01: str
    qos: list[Qos]


# What a storage scan yields: a topic declaration, a message, or the end (True = clean).
_Item = _Topic | tuple[_Topic, int, bytes] | bool


@dataclass
class RepairReport:
    """What a repair recovered."""

    path: Path
    storage: str
    counts: dict[str, int] = field(default_factory=dict)
    backup: Path | None = None
    complete: bool = False  # the storage file ended cleanly (nothing was cut off)


def _storage_file(bag: Path) -> tuple[str, Path]:
    """The one storage file of a bag folder and its storage name."""
    if not bag.exists():
        raise BagError(f"bag '{bag}' does not exist")
    if not bag.is_dir():
        raise BagError(f"'{bag}' is not a rosbag2 bag: expected a bag folder")
    found = [(s, f) for s, ext in (("mcap", "*.mcap"), ("sqlite3", "*.db3"))
             for f in sorted(bag.glob(ext))]
    if not found:
        raise BagError(f"'{bag}' is not a rosbag2 bag: no .mcap or .db3 file in it")
    if len(found) > 1:
        raise BagError(f"bag '{bag}' has {len(found)} storage files (expected one; split "
                       "bags are not repaired)")
    return found[0]


def needs_repair(bag: str | Path) -> bool:
    """True when the bag does not open as it is."""
    try:
        reader = open_reader(bag)
    except BagError:
        return True
    try:
        for _ in reader.messages():
            pass
    except Exception:  # damaged data behind an intact header
        return True
    finally:
        reader.close()
    return False


def _rihs01(msgtype: str, stored: str) -> str:
    if stored.startswith("RIHS01_"):
        return stored
    ts = typestore()
    if msgtype in ts.fielddefs:
        return ts.hash_rihs01(msgtype)
    raise BagError(f"type {msgtype} is unknown and the bag keeps no type hash for it")


def _mcap_messages(path: Path) -> Iterator[_Item]:
    """Messages of the complete MCAP records; yields True at a clean end, False when cut."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, DataEnd, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Schema] = {}
    topics: dict[int, _Topic] = {}
    with path.open("rb") as f:
        reader = StreamReader(f, record_size_limit=2**30)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    schema = schemas.get(rec.schema_id)
                    if schema is None:
                        raise BagError(f"bag file '{path}': channel {rec.topic} has no schema")
                    qos_text = rec.metadata.get("offered_qos_profiles", "")
                    topics[rec.id] = _Topic(
                        rec.topic, schema.name, schema.data.decode(),
                        _rihs01(schema.name, rec.metadata.get("topic_type_hash", "")),
                        parse_qos(qos_text) if qos_text else [])
                    yield topics[rec.id]
                elif isinstance(rec, Message):
                    if rec.channel_id in topics:
                        yield topics[rec.channel_id], rec.log_time, rec.data
                elif isinstance(rec, (DataEnd, Footer)):
                    yield True
                    return
        except (McapError, EOFError, ValueError, OSError):
            pass  # cut off here: everything before it is complete
    yield False


def _sqlite_messages(path: Path) -> Iterator[_Item]:
    """Committed rows of a recorder's sqlite3 file (a killed writer keeps its commits)."""
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        defs = {row[0]: row[1] for row in con.execute(
            "SELECT topic_type, encoded_message_definition FROM message_definitions")}
        topics: dict[int, _Topic] = {}
        for tid, name, msgtype, qos_text, thash in con.execute(
                "SELECT id, name, type, offered_qos_profiles, type_description_hash "
                "FROM topics"):
            topics[tid] = _Topic(name, msgtype, defs.get(msgtype, ""), _rihs01(msgtype, thash),
                                 parse_qos(qos_text) if qos_text else [])
            yield topics[tid]
        for tid, t_ns, data in con.execute(
                "SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id"):
            if tid in topics:
                yield topics[tid], int(t_ns), bytes(data)
        con.close()
    except sqlite3.DatabaseError as exc:
        raise BagError(f"bag file '{path}' is not a readable sqlite3 bag ({exc})") from None
    yield True


def repair(bag: str | Path, *, compress: bool = True, keep_backup: bool = True) -> RepairReport:
    """Rebuild ``bag`` from what its storage file holds; the old folder becomes BAG.damaged."""
    path = Path(bag)
    storage, file = _storage_file(path)
    tmp = path.with_name(path.name + ".repairing")
    backup = path.with_name(path.name + ".damaged")
    for p in (tmp, backup):
        if p.exists():
            raise BagError(f"'{p}' is in the way (remove it to repair '{path}')")
    source = _mcap_messages(file) if storage == "mcap" else _sqlite_messages(file)
    writer = Writer(tmp, version=9, storage_plugin=STORAGES[storage])
    if compress and storage == "mcap":
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    report = RepairReport(path, storage)
    try:
        writer.open()
        conns: dict[str, Connection] = {}
        for item in source:
            if isinstance(item, bool):
                report.complete = item
                break
            if isinstance(item, _Topic):
                if item.name not in conns:
                    conns[item.name] = writer.add_connection(
                        item.name, item.msgtype, msgdef=item.msgdef or None,
                        rihs01=item.rihs01, offered_qos_profiles=item.qos,
                        typestore=typestore())
                    report.counts[item.name] = 0
                continue
            topic, t_ns, data = item
            writer.write(conns[topic.name], t_ns, data)
            report.counts[topic.name] += 1
        writer.close()
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise BagError(f"repairing '{path}': cannot write '{tmp}' ({exc.strerror})") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    path.rename(backup)
    tmp.rename(path)
    if keep_backup:
        report.backup = backup
    else:
        shutil.rmtree(backup)
    return report
