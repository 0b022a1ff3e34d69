"""Every row a damaged rosbag2 sqlite3 file still gives, and the ranges it does not.

A damaged page of an sqlite3 file makes every query that touches it fail ("database
disk image is malformed"), so one ``SELECT`` of all messages stops at the first bad
page. Rows are read here in id ranges instead; a range that fails is halved until the
unreadable rows are found one by one, and every other row is kept. A ``.db3.zstd`` file
(rosbag2's whole-file compression) is decompressed into a temporary copy first.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from twomass_bags.salvage import Damage
from twomass_common.errors import BagError

__all__ = ["SqliteScan", "SqliteTopic", "plain_file"]

_CHUNK = 4096  # rows per query
_EMPTY_AFTER = 16  # empty chunks in a row that end a scan whose last id is unknown


@contextlib.contextmanager
def plain_file(file: Path) -> Iterator[Path]:
    """The sqlite3 file itself, or a decompressed temporary copy of a ``.zstd`` one."""
    if file.suffix != ".zstd":
        yield file
        return
    import zstandard

    fd, tmp = tempfile.mkstemp(prefix="twomass-bag-", suffix=".db3")
    try:
        try:
            with file.open("rb") as src, os.fdopen(fd, "wb") as dst:
                zstandard.ZstdDecompressor().copy_stream(src, dst)
        except zstandard.ZstdError as exc:
            raise BagError(f"storage file {file.name} does not decompress ({exc})") from None
        except OSError as exc:
            raise BagError(f"storage file {file.name}: cannot decompress it "
                           f"({exc.strerror})") from None
        yield Path(tmp)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


@dataclass(frozen=True)
class SqliteTopic:
    """One row of the ``topics`` table."""

    id: int
    name: str
    msgtype: str
    qos: str
    type_hash: str


@dataclass
class SqliteScan:
    """Topics, definitions and readable messages of one (plain) sqlite3 bag file."""

    file: Path
    topics: dict[int, SqliteTopic] = field(default_factory=dict)
    definitions: dict[str, str] = field(default_factory=dict)
    damage: list[Damage] = field(default_factory=list)

    def __post_init__(self) -> None:
        """Open the file read-only and read its small tables."""
        try:
            self._con = sqlite3.connect(f"file:{self.file}?mode=ro", uri=True)
            for tid, name, msgtype, qos, thash in self._con.execute(
                    "SELECT id, name, type, offered_qos_profiles, type_description_hash "
                    "FROM topics"):
                self.topics[int(tid)] = SqliteTopic(int(tid), str(name), str(msgtype),
                                                    str(qos or ""), str(thash or ""))
        except sqlite3.DatabaseError as exc:
            raise BagError(f"storage file {self.file.name} is not a readable sqlite3 bag "
                           f"({exc})") from None
        with contextlib.suppress(sqlite3.DatabaseError):  # older bags have no such table
            self.definitions = {str(t): str(d) for t, d in self._con.execute(
                "SELECT topic_type, encoded_message_definition FROM message_definitions")}

    def close(self) -> None:
        """Close the database."""
        self._con.close()

    def _rows(self, a: int, b: int, bad: list[int]) -> list[tuple[int, int, int, bytes]]:
        """Rows with ids in [a, b]; ids that cannot be read go to ``bad``."""
        try:
            return [(int(i), int(tid), int(t), bytes(d)) for i, tid, t, d in self._con.execute(
                "SELECT id, topic_id, timestamp, data FROM messages WHERE id BETWEEN ? AND ? "
                "ORDER BY id", (a, b))]
        except sqlite3.DatabaseError:
            if a == b:
                bad.append(a)
                return []
            mid = (a + b) // 2
            return self._rows(a, mid, bad) + self._rows(mid + 1, b, bad)

    def _last_id(self) -> int | None:
        try:
            row = self._con.execute("SELECT MAX(id) FROM messages").fetchone()
            return int(row[0]) if row and row[0] is not None else 0
        except sqlite3.DatabaseError:
            return None

    def messages(self) -> Iterator[tuple[int, int, bytes]]:
        """(topic id, log time [ns], raw message) of every readable row, in id order.

        Unreadable rows are recorded in ``damage`` as they are met, with the times of
        the readable rows around them.
        """
        self.damage = []
        last = self._last_id()
        start, empty, t_prev = 1, 0, None
        open_damage: Damage | None = None
        while (last is not None and start <= last) or (last is None and empty < _EMPTY_AFTER):
            bad: list[int] = []
            rows = self._rows(start, start + _CHUNK - 1, bad)
            empty = empty + 1 if not rows and not bad else 0
            events = sorted([(i, None) for i in bad] + [(r[0], r) for r in rows],
                            key=lambda e: e[0])
            for rid, row in events:
                if row is None:
                    if open_damage is not None and open_damage.end == rid - 1:
                        open_damage.end = rid
                    else:
                        open_damage = Damage(rid, rid, "unreadable rows (a damaged page)",
                                             t_before=t_prev, unit="rows")
                        self.damage.append(open_damage)
                    continue
                _, tid, t_ns, data = row
                if open_damage is not None:
                    open_damage.t_after = t_ns
                    open_damage = None
                t_prev = t_ns
                yield tid, t_ns, data
            start += _CHUNK
