"""``twomass bag repair``: rebuild a damaged bag from every intact record it still holds.

Whatever is damaged (a bad magic or header, a corrupt chunk in the middle, a cut-off
end, a missing summary or footer, a missing or corrupt ``metadata.yaml``), every intact
MCAP chunk and message record (``salvage.McapScan``) or every committed sqlite3 row is
written into a fresh bag of the same storage and name. The original is replaced only
when the new bag holds at least as many messages as a plain read of the original gives;
it is kept as ``BAG.damaged`` unless ``keep_backup`` is False. Otherwise the original
stays untouched and the repair is an error.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import sqlite3
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, Writer
from rosbags.rosbag2.metadata import parse_qos

from twomass_bags import mcapbulk
from twomass_bags.bagio import RUN_INFO_KEY, STORAGES
from twomass_bags.codec import typestore
from twomass_bags.health import inspect, read_metadata, storage_file
from twomass_bags.salvage import McapChannel, McapScan, plain_mcap_count
from twomass_bags.sqlitescan import SqliteScan, plain_file
from twomass_common import topics
from twomass_common.errors import BagError
from twomass_common.files import os_reason

__all__ = ["RepairReport", "needs_repair", "plain_read_count", "repair"]


@dataclass(frozen=True)
class _Topic:
    name: str
    msgtype: str
    msgdef: str
    rihs01: str
    qos: list[Qos]
    serialization: str = "cdr"


@dataclass
class RepairReport:
    """What a repair recovered, what it could not, and where the original went."""

    path: Path
    storage: str
    counts: dict[str, int] = field(default_factory=dict)
    lost: dict[str, int] = field(default_factory=dict)  # per topic, where the bag says more
    damage: list[str] = field(default_factory=list)  # one line per damaged range
    plain: int = 0  # messages a plain read of the original gives
    backup: Path | None = None
    complete: bool = False  # the original storage file had no damage at all


def needs_repair(bag: str | Path) -> bool:
    """True when the bag is damaged or its metadata.yaml disagrees with its storage file."""
    return bool(inspect(bag).problems)


def plain_read_count(bag: str | Path) -> int:
    """Messages a plain reader (rosbags, or the mcap reader) gets before its first error."""
    path = Path(bag)
    storage, file = storage_file(path)
    best = 0
    if (path / "metadata.yaml").exists():
        n = 0
        try:
            with Reader(path) as reader:
                for _ in reader.messages():
                    n += 1
        except Exception:  # whatever a damaged bag makes rosbags raise: stop there
            pass
        best = n
    if storage == "mcap":
        best = max(best, plain_mcap_count(file))
    else:
        n = 0
        try:
            with plain_file(file) as db:
                con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
                try:
                    # Read, not COUNT(*): an index can count rows whose page is unreadable.
                    for _ in con.execute("SELECT data FROM messages"):
                        n += 1
                finally:
                    con.close()
        except (sqlite3.DatabaseError, BagError):
            pass
        best = max(best, n)
    return best


def _rihs01(msgtype: str, stored: str, msgdef: str) -> str:
    """The type hash: stored with the topic, else computed from the type's definition."""
    if stored.startswith("RIHS01_"):
        return stored
    ts = typestore()
    if msgtype in ts.fielddefs:
        return ts.hash_rihs01(msgtype)
    if msgdef:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        try:
            own = get_typestore(Stores.ROS2_JAZZY)
            own.register(get_types_from_msg(msgdef, msgtype))
            return own.hash_rihs01(msgtype)
        except Exception:  # a definition rosbags cannot parse: no hash to be had
            pass
    raise BagError(f"type {msgtype} is unknown and the bag keeps no type hash for it")


def _yaml_topics(meta: dict[str, Any] | None) -> dict[str, dict[str, Any]]:
    """topic_metadata of metadata.yaml by topic name (empty when there is none)."""
    if meta is None:
        return {}
    out = {}
    for t in meta.get("topics_with_message_count") or []:
        tm = t["topic_metadata"]
        if isinstance(tm, dict):
            out[str(tm["name"])] = tm
    return out


def _qos(text: Any) -> list[Qos]:
    if not text:
        return []
    try:
        return parse_qos(text if isinstance(text, str) else yaml.safe_dump(text))
    except Exception:  # QoS text that does not parse is left out, not fatal
        return []


def _mcap_topic(scan: McapScan, ch: McapChannel, yml: dict[str, dict[str, Any]]) -> _Topic:
    """Everything a rosbags connection needs for one channel, from the file or the yaml."""
    meta = yml.get(ch.topic, {})
    schema = scan.schemas.get(ch.schema_id)
    msgtype = schema.name if schema is not None else str(meta.get("type", ""))
    if not msgtype:
        raise BagError(f"topic {ch.topic}: its type was in a damaged part of the bag and "
                       "metadata.yaml does not name it")
    msgdef = schema.data.decode(errors="replace") if schema is not None else ""
    if not msgdef and msgtype in typestore().fielddefs:
        msgdef, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    stored = ch.metadata.get("topic_type_hash", "") or str(meta.get("type_description_hash",
                                                                    ""))
    qos_text = ch.metadata.get("offered_qos_profiles") or meta.get("offered_qos_profiles")
    return _Topic(ch.topic, msgtype, msgdef, _rihs01(msgtype, stored, msgdef), _qos(qos_text),
                  ch.message_encoding or "cdr")


def _mcap_items(scan: McapScan, yml: dict[str, dict[str, Any]], skipped: list[str]
                ) -> Iterator[_Topic | tuple[_Topic, int, bytes]]:
    """Topics and messages of the intact records, topics declared before their messages."""
    known: dict[int, _Topic | None] = {}
    for cid, t, data in scan.messages():
        if cid not in known:
            try:
                known[cid] = _mcap_topic(scan, scan.channels[cid], yml)
            except BagError as exc:
                known[cid] = None
                skipped.append(str(exc))
            if known[cid] is not None:
                yield known[cid]  # type: ignore[misc]
        topic = known[cid]
        if topic is not None:
            yield topic, t, data
    for cid, ch in sorted(scan.channels.items()):  # topics without a message left
        if cid not in known:
            try:
                empty = _mcap_topic(scan, ch, yml)
            except BagError:
                continue  # an empty topic of unknown type: nothing to keep
            yield empty


def _sqlite_items(path: Path) -> Iterator[_Topic | tuple[_Topic, int, bytes]]:
    """Every readable row of a sqlite3 file (a killed writer keeps its commits; a damaged
    page costs its rows only), compressed or not."""
    with plain_file(path) as db:
        scan = SqliteScan(db)
        try:
            found: dict[int, _Topic] = {}
            for tid, t in sorted(scan.topics.items()):
                msgdef = scan.definitions.get(t.msgtype, "")
                found[tid] = _Topic(t.name, t.msgtype, msgdef,
                                    _rihs01(t.msgtype, t.type_hash, msgdef), _qos(t.qos))
                yield found[tid]
            for tid, t_ns, data in scan.messages():
                if tid in found:
                    yield found[tid], t_ns, data
        finally:
            scan.close()


def _custom_data(meta: dict[str, Any] | None, scan: McapScan | None,
                 run_info: str | None) -> dict[str, str]:
    """custom_data to carry over: metadata.yaml's, else the copy MCAP keeps, else run_info."""
    for source in (meta, _mcap_metadata(scan)):
        if source and isinstance(source.get("custom_data"), dict):
            return {str(k): str(v) for k, v in source["custom_data"].items()}
    return {RUN_INFO_KEY: run_info} if run_info else {}


def _mcap_metadata(scan: McapScan | None) -> dict[str, Any] | None:
    """The metadata.yaml that rosbag2 writers also store inside the MCAP file."""
    if scan is None or "rosbag2" not in scan.metadata:
        return None
    try:
        doc = yaml.safe_load(scan.metadata["rosbag2"].get("serialized_metadata", ""))
        info = doc.get("rosbag2_bagfile_information", doc)
        return info if isinstance(info, dict) else None
    except (yaml.YAMLError, AttributeError):
        return None


def _string_data(raw: bytes) -> str | None:
    try:
        return str(typestore().deserialize_cdr(raw, topics.STRING).data)  # type: ignore[attr-defined]
    except Exception:  # not a String after all: no run_info to carry over
        return None


def _count(bag: Path) -> int:
    """Messages of a freshly written bag, read back with rosbags."""
    with Reader(bag) as reader:
        return sum(1 for _ in reader.messages())


_LOCK = "owner.lock"  # held (flock) by the repair that works in the folder
_YOUNG = 5.0  # s: a folder this new without its lock may be a repair just starting


def _own(work: Path) -> int:
    """Mark ``work`` as this process's: a lock that ends with the process, however it ends."""
    fd = os.open(work / _LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


def _clear_stale(work: Path) -> None:
    """Remove the work folder of a repair that was killed (nobody holds its lock)."""
    if not work.is_dir() or work.is_symlink():
        return
    try:
        fd = os.open(work / _LOCK, os.O_RDWR | os.O_CLOEXEC)
    except FileNotFoundError:
        if time.time() - work.stat().st_mtime < _YOUNG:
            return  # another repair may have just made it: in the way
        shutil.rmtree(work, ignore_errors=True)
        return
    except OSError:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return  # a live repair holds it: in the way
    finally:
        os.close(fd)
    shutil.rmtree(work, ignore_errors=True)


def repair(bag: str | Path, *, compress: bool = True, keep_backup: bool = True) -> RepairReport:
    """Rebuild ``bag`` from its intact records; the original becomes BAG.damaged."""
    path = Path(bag)
    storage, file = storage_file(path)
    work = path.with_name(f".{path.name}.repairing")
    backup = path.with_name(path.name + ".damaged")
    _clear_stale(work)
    for p in (work, backup):
        if os.path.lexists(p):
            raise BagError(f"'{p}' is in the way (remove it to repair '{path}')")
    health = inspect(path)
    plain = plain_read_count(path)
    meta, _ = read_metadata(path)
    yml = _yaml_topics(meta)
    scan = McapScan(file) if storage == "mcap" else None
    skipped: list[str] = []
    source = _mcap_items(scan, yml, skipped) if scan is not None else _sqlite_items(file)
    try:
        work.mkdir()
        lock = _own(work)
    except OSError as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise BagError(f"repairing '{path}': cannot write beside it ({os_reason(exc)}); the "
                       "original is unchanged") from None
    tmp = work / path.name  # the storage file is named after the bag, as rosbags does
    report = RepairReport(path, storage, plain=plain)
    run_info: str | None = None
    try:
        writer = Writer(tmp, version=9, storage_plugin=STORAGES[storage])
        if compress and storage == "mcap":
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.open()
        mcapbulk.install_crc(writer)
        conns: dict[str, Connection] = {}
        for item in source:
            if isinstance(item, _Topic):
                if item.name not in conns:
                    conns[item.name] = writer.add_connection(
                        item.name, item.msgtype, msgdef=item.msgdef or None,
                        rihs01=item.rihs01, serialization_format=item.serialization,
                        offered_qos_profiles=item.qos, typestore=typestore())
                    report.counts[item.name] = 0
                continue
            topic, t_ns, data = item
            writer.write(conns[topic.name], t_ns, data)
            report.counts[topic.name] += 1
            if topic.name == topics.RUN_INFO and topic.msgtype == topics.STRING:
                run_info = _string_data(data)
        for key, value in _custom_data(meta, scan, run_info).items():
            writer.set_custom_data(key, value)
        writer.close()
        written = _count(tmp)
    except OSError as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise BagError(f"repairing '{path}': cannot write '{work}' ({os_reason(exc)}); the "
                       "original is unchanged") from None
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    finally:
        os.close(lock)
    report.complete = not health.damage and not health.problems
    report.damage = health.damage_lines() + [f"left out: {w}" for w in skipped]
    report.lost = {t: n - report.counts.get(t, 0) for t, n in (health.expected or {}).items()
                   if n > report.counts.get(t, 0)}
    if written == 0 or written < plain:
        shutil.rmtree(work, ignore_errors=True)
        why = ("no intact message was found" if written == 0 else
               f"the repaired bag would hold {written} messages, a plain read gives {plain}")
        raise BagError(f"repairing '{path}': {why}; the original is kept unchanged")
    try:
        path.rename(backup)
    except OSError as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise BagError(f"repairing '{path}': cannot move the original aside "
                       f"({os_reason(exc)}); it is unchanged") from None
    tmp.rename(path)
    shutil.rmtree(work, ignore_errors=True)
    if keep_backup:
        report.backup = backup
    else:
        shutil.rmtree(backup)
    return report
