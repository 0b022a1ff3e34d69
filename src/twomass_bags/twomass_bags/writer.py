"""Crash-safe bag writing for the recorder: raw CDR bytes in, a rosbag2 bag out, loss bounded.

Pure (no rclpy): the recorder node feeds it, tests drive it directly. Every
``flush_period`` seconds the open MCAP chunk is closed and the file is flushed and
fsync'd (sqlite3: the transaction is committed), so a SIGKILL or a power cut loses at
most the messages of the last ``flush_period`` (plus what the OS had not delivered
yet); ``twomass bag repair`` then rebuilds the index and ``metadata.yaml``.
"""

from __future__ import annotations

import errno
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Writer
from rosbags.rosbag2.errors import WriterError
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from twomass_bags import mcapbulk
from twomass_bags.bagio import STORAGES
from twomass_bags.codec import typestore
from twomass_common.errors import BagError
from twomass_common.files import refuse_existing

__all__ = ["DEFAULT_FLUSH_PERIOD", "BagRecorder", "make_qos"]

DEFAULT_FLUSH_PERIOD = 0.5  # s; the bound on what a kill can lose, kept under 1 s
_INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE


def _time(ns: int) -> QosTime:
    """A QoS duration from nanoseconds, written as rosbag2 Jazzy writes an infinite one."""
    ns = min(int(ns), _INFINITE_NS)
    return QosTime(*divmod(ns, 1_000_000_000))


def make_qos(*, history: int, depth: int, reliability: int, durability: int,
             deadline_ns: int, lifespan_ns: int, liveliness: int, lease_ns: int,
             avoid_ros_namespace_conventions: bool = False) -> Qos:
    """A rosbags QoS record from the integer policies rclpy reports (same numbering as rmw)."""
    return Qos(QosHistory(history), int(depth), QosReliability(reliability),
               QosDurability(durability), _time(deadline_ns), _time(lifespan_ns),
               QosLiveliness(liveliness), _time(lease_ns), bool(avoid_ros_namespace_conventions))


def _os_error(path: Path, exc: OSError) -> BagError:
    """One line for a failed write: full disk, no permission, anything else."""
    if exc.errno == errno.ENOSPC:
        why = "the disk is full"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        why = "no permission to write there"
    else:
        why = exc.strerror or str(exc)
    return BagError(f"output bag '{path}': cannot write ({why}); what was flushed before "
                    f"is kept, mend it with 'twomass bag repair {path}'")


def _taken(path: Path) -> BagError:
    """The bag folder was made by another command between our check and our mkdir."""
    return BagError(f"output bag '{path}' already exists (another command created it at the "
                    "same moment; choose another output name)")


class BagRecorder:
    """Writes received messages into a new bag and flushes at least every ``flush_period``."""

    def __init__(self, path: str | Path, *, storage: str = "mcap", compress: bool = True,
                 flush_period: float = DEFAULT_FLUSH_PERIOD,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """Create the bag folder ``path`` (which must not exist) and open its storage."""
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f"unknown storage {storage!r} (expected one of: "
                           f"{', '.join(STORAGES)})")
        if not flush_period > 0:
            raise BagError(f"flush period {flush_period} s: expected a positive number")
        if not str(path):
            raise BagError("output bag '': expected a folder name")
        refuse_existing(path, "output bag", error=BagError,
                        hint="choose another output name or delete that bag")
        parent = self.path.absolute().parent
        if not parent.is_dir():
            raise BagError(f"output bag '{self.path}': folder '{parent}' does not exist")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise BagError(f"output bag '{self.path}': folder '{parent}' is not writable")
        self.storage = storage
        self.flush_period = float(flush_period)
        self._clock = clock
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        except WriterError:
            raise _taken(self.path) from None
        if compress and storage == "mcap":
            # Chunk compression keeps every flushed chunk readable on its own; sqlite3
            # has only whole-file compression, which a killed recorder would never apply.
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        try:
            self._writer.open()
        except WriterError:
            raise _taken(self.path) from None
        except OSError as exc:
            raise _os_error(self.path, exc) from None
        mcapbulk.install_crc(self._writer)  # chunks with CRC: repair tells intact from damaged
        self._conns: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self.types: dict[str, str] = {}
        self._next_flush = self._clock() + self.flush_period
        self._dirty = False
        self._closed = False
        self.failed: BagError | None = None

    # -- topics -----------------------------------------------------------------------

    def can_record(self, msgtype: str) -> bool:
        """True when the message definition of ``msgtype`` is known (it goes into the bag)."""
        return msgtype in typestore().fielddefs

    def add(self, topic: str, msgtype: str, *, qos: Sequence[Qos] = (),
            type_hash: str | None = None) -> None:
        """Declare ``topic`` before its first message; QoS are the publishers' offered ones."""
        if topic in self._conns:
            return
        ts = typestore()
        if msgtype not in ts.fielddefs:
            raise BagError(f"topic {topic}: message type {msgtype} is unknown to the "
                           "ROS 2 Jazzy typestore (cannot store its definition)")
        msgdef, _ = ts.generate_msgdef(msgtype, ros_version=2)
        rihs01 = type_hash if type_hash and type_hash.startswith("RIHS01_") \
            else ts.hash_rihs01(msgtype)
        self._guard(lambda: self._conns.__setitem__(topic, self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=list(qos))))
        self.counts[topic] = 0
        self.types[topic] = msgtype
        self._dirty = True

    # -- messages ---------------------------------------------------------------------

    def write(self, topic: str, t_ns: int, raw: bytes) -> None:
        """Write one message received at ``t_ns`` (ns); flushes when the period is over."""
        if self.failed is not None:
            raise self.failed
        try:
            self._writer.write(self._conns[topic], t_ns, raw)
        except OSError as exc:
            self._fail(exc)
        self.counts[topic] += 1
        self._dirty = True
        if self._clock() >= self._next_flush:
            self.flush()

    def poll(self) -> None:
        """Flush if the period is over (call it from an idle timer too)."""
        if self._clock() >= self._next_flush:
            self.flush()

    def flush(self) -> None:
        """Make everything written so far durable: close the chunk, fsync (or commit)."""
        self._next_flush = self._clock() + self.flush_period
        if not self._dirty or self._closed or self.failed is not None:
            return
        self._guard(self._flush_storage)
        self._dirty = False

    def _flush_storage(self) -> None:
        st = self._writer.storage
        if isinstance(st, McapWriter):
            if st.chunk.bio.tell():
                st.close_chunk()
            st.bio.flush()
            os.fsync(st.bio.fileno())
        elif isinstance(st, Sqlite3Writer):
            st.conn.commit()

    def _guard(self, action: Callable[[], Any]) -> None:
        try:
            action()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        self.failed = _os_error(self.path, exc)
        raise self.failed

    # -- end --------------------------------------------------------------------------

    def set_custom_data(self, key: str, value: str) -> None:
        """A key/value pair for ``custom_data`` of the bag's metadata.yaml (set before close)."""
        self._writer.set_custom_data(key, value)

    def close(self) -> dict[str, int]:
        """Finish the bag (index, metadata.yaml); returns the message count per topic."""
        if self._closed:
            return dict(self.counts)
        self._closed = True
        if self.failed is not None:
            # Storage is in an unknown state: leave the flushed part for repair.
            self._writer.storage = None
            raise self.failed
        try:
            self._writer.close()
        except OSError as exc:
            self.failed = _os_error(self.path, exc)
            raise self.failed from None
        return dict(self.counts)

    @property
    def closed(self) -> bool:
        """True once the bag is finished."""
        return self._closed

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
