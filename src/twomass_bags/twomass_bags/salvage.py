"""Reading every intact record of a damaged MCAP file, and saying what could not be read.

An MCAP file is a magic, then records of opcode (1 byte) + body length (8) + body. A
plain reader stops at the first record that does not parse; this one notes the damaged
byte range and scans forward for the next position where a record parses strictly
(lengths that add up, known compression, a chunk that decompresses to its stated size
and CRC, chunk records that tile its data exactly, message times inside the chunk's
range). So a bad magic, a corrupt chunk in the middle, a cut-off end or a missing
summary cost only what they destroyed. The message index records that follow a lost
chunk, the summary's chunk index and the neighbouring chunks tell which topics and
which time range were lost.
"""

from __future__ import annotations

import mmap
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["MAGIC", "Damage", "McapChannel", "McapScan", "McapSchema", "plain_mcap_count"]

MAGIC = b"\x89MCAP0\r\n"
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel, sequence, log time, publish time

HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, MESSAGE_INDEX, CHUNK_INDEX = range(1, 9)
ATTACHMENT, ATTACHMENT_INDEX, STATISTICS, METADATA, METADATA_INDEX = range(9, 14)
SUMMARY_OFFSET, DATA_END = 14, 15
# Records that carry enough structure to trust when found by scanning through garbage.
_STRONG = (SCHEMA, CHANNEL, CHUNK, MESSAGE_INDEX, CHUNK_INDEX, STATISTICS, METADATA,
           METADATA_INDEX, DATA_END, FOOTER)
_WINDOW = 1 << 20  # bytes searched per numpy pass while resynchronising


class _Bad(Exception):
    """A record that does not parse (the reason is the message)."""


@dataclass(frozen=True)
class McapSchema:
    """A schema record: the message type and its definition."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class McapChannel:
    """A channel record: topic, schema and metadata (rosbag2 keeps the QoS there)."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class Damage:
    """A byte range of the file that could not be read, and what it held as far as known."""

    start: int
    end: int
    reason: str
    t_start: int | None = None  # ns; the lost range, from the chunk or its index if known
    t_end: int | None = None
    t_before: int | None = None  # last recovered log time before the damage
    t_after: int | None = None  # first recovered log time after it
    lost: dict[int, int] = field(default_factory=dict)  # channel id -> messages, if indexed
    unit: str = "bytes"  # what start and end count (sqlite3: "rows", by id)

    def time_range(self) -> tuple[int | None, int | None]:
        """The lost time range: exact when indexed, else between the neighbours."""
        if self.t_start is not None and self.t_end is not None:
            return self.t_start, self.t_end
        return self.t_before, self.t_after


class _Reader:
    """Bounds-checked little-endian reads from a byte buffer."""

    def __init__(self, buf: bytes | memoryview | mmap.mmap, pos: int, end: int) -> None:
        self.buf, self.pos, self.end = buf, pos, end

    def take(self, n: int) -> int:
        p = self.pos
        if n < 0 or p + n > self.end:
            raise _Bad("field runs past the end of its record")
        self.pos = p + n
        return p

    def u16(self) -> int:
        return int(_U16.unpack_from(self.buf, self.take(2))[0])

    def u32(self) -> int:
        return int(_U32.unpack_from(self.buf, self.take(4))[0])

    def u64(self) -> int:
        return int(_U64.unpack_from(self.buf, self.take(8))[0])

    def raw(self, n: int) -> bytes:
        p = self.take(n)
        return bytes(self.buf[p:p + n])

    def string(self) -> str:
        try:
            return self.raw(self.u32()).decode()
        except UnicodeDecodeError:
            raise _Bad("string is not UTF-8") from None

    def string_map(self) -> dict[str, str]:
        size = self.u32()
        stop = self.pos + size
        if stop > self.end:
            raise _Bad("map runs past the end of its record")
        out: dict[str, str] = {}
        while self.pos < stop:
            k = self.string()
            out[k] = self.string()
        if self.pos != stop:
            raise _Bad("map entries do not fill the map")
        return out

    def done(self) -> None:
        if self.pos != self.end:
            raise _Bad("fields do not fill the record")


def _decompress(compression: str, data: bytes, size: int, *, partial: bool) -> bytes:
    """The chunk's records; ``partial``: as much as a cut-off stream gives (possibly b'')."""
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        try:
            if partial:
                return bytes(zstandard.ZstdDecompressor().decompressobj().decompress(data))
            return bytes(zstandard.ZstdDecompressor().decompress(data, max_output_size=size))
        except zstandard.ZstdError as exc:
            if partial:
                return b""
            raise _Bad(f"zstd data does not decompress ({exc})") from None
    if compression == "lz4":
        import lz4.frame

        try:
            if partial:
                return bytes(lz4.frame.LZ4FrameDecompressor().decompress(data))
            return bytes(lz4.frame.decompress(data))
        except RuntimeError as exc:
            if partial:
                return b""
            raise _Bad(f"lz4 data does not decompress ({exc})") from None
    raise _Bad(f"unknown chunk compression {compression!r}")


class McapScan:
    """One pass over an MCAP file that yields every intact message, tolerating damage.

    Iterate ``messages()``; afterwards ``schemas``, ``channels``, ``damage``, ``complete``
    and the summary's ``statistics`` / ``chunk_index`` / ``metadata`` describe the file.
    """

    def __init__(self, path: str | Path) -> None:
        """Scan ``path`` (an .mcap file) when ``messages()`` is iterated."""
        self.path = Path(path)
        self.schemas: dict[int, McapSchema] = {}
        self.channels: dict[int, McapChannel] = {}
        self.damage: list[Damage] = []
        self.recovered: dict[int, int] = {}  # channel id -> messages yielded
        self.unresolved: dict[int, int] = {}  # channel id -> messages whose channel was lost
        self.statistics: dict[int, int] | None = None  # channel id -> count, from the summary
        self.chunk_index: list[tuple[int, int, int, int]] = []  # offset, length, t0, t1
        self.metadata: dict[str, dict[str, str]] = {}
        self.magic_ok = False
        self.footer = False  # the footer and the closing magic were read
        self.chunks_ok = 0
        self.chunks_bad = 0
        self.size = 0
        self._last_t: int | None = None
        self._pending_after: list[Damage] = []
        self._lost_chunk: Damage | None = None  # message indexes after it count its losses

    @property
    def complete(self) -> bool:
        """True when the file read from magic to footer without any damage."""
        return self.magic_ok and self.footer and not self.damage

    # -- records ------------------------------------------------------------------------

    def _check(self, buf: mmap.mmap | bytes, pos: int, strong: bool) -> int | None:
        """End offset of a record that parses at ``pos``, else None."""
        if pos + 9 > self.size:
            return None
        op = buf[pos]
        if not 1 <= op <= 15 or (strong and op not in _STRONG):
            return None
        length = int(_U64.unpack_from(buf, pos + 1)[0])
        end = pos + 9 + length
        if end > self.size or (op == FOOTER and end + 8 != self.size):
            return None  # a footer is only the footer right before the closing magic
        try:
            self._validate(buf, op, pos + 9, end)
        except _Bad:
            return None
        return end

    def _validate(self, buf: mmap.mmap | bytes, op: int, a: int, b: int) -> None:
        """Raise _Bad unless the body [a, b) has the structure of record ``op``."""
        r = _Reader(buf, a, b)
        if op == HEADER:
            r.string()
            r.string()
        elif op == FOOTER:
            r.take(20)
        elif op == SCHEMA:
            if r.u16() == 0:
                raise _Bad("schema id 0")
            r.string()
            r.string()
            r.take(r.u32())
        elif op == CHANNEL:
            r.take(4)
            r.string()
            r.string()
            r.string_map()
        elif op == MESSAGE:
            r.take(22)
            r.pos = b
        elif op == CHUNK:
            t0, t1 = r.u64(), r.u64()
            r.take(12)
            if r.string() not in ("", "zstd", "lz4"):
                raise _Bad("unknown chunk compression")
            r.take(r.u64())
            if t0 > t1 and t0 != 2**63 - 1:
                raise _Bad("chunk ends before it starts")
        elif op == MESSAGE_INDEX:
            r.take(2)
            n = r.u32()
            if n % 16:
                raise _Bad("message index entries are 16 bytes")
            r.take(n)
        elif op == CHUNK_INDEX:
            r.take(32)
            n = r.u32()
            if n % 10:
                raise _Bad("chunk index offsets are 10 bytes")
            r.take(n + 8)
            r.string()
            r.take(16)
        elif op == STATISTICS:
            r.take(8 + 2 + 4 * 4 + 16)
            n = r.u32()
            if n % 10:
                raise _Bad("statistics entries are 10 bytes")
            r.take(n)
        elif op == METADATA:
            r.string()
            r.string_map()
        elif op == METADATA_INDEX:
            r.take(16)
            r.string()
        elif op == SUMMARY_OFFSET:
            r.take(17)
        elif op == DATA_END:
            r.take(4)
        elif op == ATTACHMENT:
            r.take(16)
            r.string()
            r.string()
            r.take(r.u64())
            r.take(4)
        elif op == ATTACHMENT_INDEX:
            r.take(32)
            r.string()
            r.string()
        r.done()

    def _resync(self, buf: mmap.mmap | bytes, pos: int) -> int:
        """The next offset after ``pos`` where a strong record parses (or the file size)."""
        arr = np.frombuffer(buf, dtype=np.uint8)
        ops = np.array(_STRONG, dtype=np.uint8)
        start = pos + 1
        while start + 9 <= self.size:
            stop = min(self.size - 8, start + _WINDOW)
            seg = arr[start:stop + 8]
            m = np.isin(seg[:stop - start], ops)
            # A length past 2**40 bytes is no record: the 3 top bytes of the length are 0.
            m &= (seg[6:6 + stop - start] == 0) & (seg[7:7 + stop - start] == 0) \
                & (seg[8:8 + stop - start] == 0)
            for q in (np.flatnonzero(m) + start).tolist():
                if self._check(buf, q, strong=True) is not None:
                    return int(q)
            start = stop
        return self.size

    def _chunk_records(self, data: bytes, t0: int, t1: int, *, partial: bool
                       ) -> tuple[list[tuple[int, int, int, int]], bool]:
        """Records (op, start, end, log time) of a chunk's data; ``partial``: stop at a cut."""
        out: list[tuple[int, int, int, int]] = []
        pos, n = 0, len(data)
        while pos < n:
            if pos + 9 > n:
                if partial:
                    return out, False
                raise _Bad("chunk data ends inside a record header")
            op = data[pos]
            length = int(_U64.unpack_from(data, pos + 1)[0])
            end = pos + 9 + length
            if end > n:
                if partial:
                    return out, False
                raise _Bad("a record runs past the end of the chunk data")
            t = 0
            if op == MESSAGE:
                if length < 22:
                    raise _Bad("message record too short")
                t = int(_U64.unpack_from(data, pos + 15)[0])
                if not t0 <= t <= t1:
                    raise _Bad("message time outside the chunk's range")
            elif op in (SCHEMA, CHANNEL):
                self._validate(data, op, pos + 9, end)
            elif op not in range(1, 16):
                raise _Bad(f"unknown opcode {op:#x} inside the chunk")
            out.append((op, pos, end, t))
            pos = end
        return out, True

    def _register(self, buf: bytes | mmap.mmap, op: int, a: int, b: int) -> None:
        """Keep a schema or channel declaration (the first one of an id wins)."""
        r = _Reader(buf, a, b)
        if op == SCHEMA:
            sid = r.u16()
            name, enc = r.string(), r.string()
            data = r.raw(r.u32())
            self.schemas.setdefault(sid, McapSchema(sid, name, enc, data))
        else:
            cid, sid = r.u16(), r.u16()
            topic, enc = r.string(), r.string()
            self.channels.setdefault(cid, McapChannel(cid, sid, topic, enc, r.string_map()))

    def _note(self, dmg: Damage) -> None:
        dmg.t_before = self._last_t
        self.damage.append(dmg)
        self._pending_after.append(dmg)
        self._lost_chunk = dmg

    def _seen(self, t: int) -> None:
        self._last_t = t if self._last_t is None else max(self._last_t, t)
        if self._pending_after:
            for d in self._pending_after:
                d.t_after = t
            self._pending_after = []

    # -- the pass -----------------------------------------------------------------------

    def messages(self) -> Iterator[tuple[int, int, bytes]]:
        """(channel id, log time, CDR bytes) of every intact message, in file order."""
        with self.path.open("rb") as fh:
            self.size = self.path.stat().st_size
            if self.size == 0:
                self.damage.append(Damage(0, 0, "the file is empty"))
                return
            buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
            try:
                yield from self._scan(buf)
            finally:
                buf.close()

    def _scan(self, buf: mmap.mmap) -> Iterator[tuple[int, int, bytes]]:
        held: list[tuple[int, int, bytes]] = []  # messages whose channel is not known yet
        self.magic_ok = buf[:8] == MAGIC
        pos = 8 if self.magic_ok else 0
        if not self.magic_ok:
            nxt = self._resync(buf, -1) if self._check(buf, 0, True) is None else 0
            self._note(Damage(0, nxt, "the file does not start with the MCAP magic"))
            self._lost_chunk = None
            pos = nxt
        while pos < self.size:
            end = self._check(buf, pos, strong=False)
            if end is None:
                cut = self._cut_chunk(buf, pos)
                if cut is not None:
                    yield from self._emit(cut[1], cut[2], held)
                nxt = self._resync(buf, pos)
                dmg = cut[0] if cut is not None else Damage(
                    pos, nxt, "unreadable bytes" if nxt < self.size else "the file is cut off")
                dmg.end = nxt
                self._note(dmg)
                self._lost_chunk = None  # a message index found after garbage may be anyone's
                pos = nxt
                continue
            op = buf[pos]
            if op != MESSAGE_INDEX:
                self._lost_chunk = None
            if op == CHUNK:
                yield from self._good_chunk(buf, pos, end, held)
            elif op in (SCHEMA, CHANNEL):
                self._register(buf, op, pos + 9, end)
                yield from self._release(held, final=False)
            elif op == MESSAGE:
                cid, _seq, t, _pt = _MSG_HEAD.unpack_from(buf, pos + 9)
                self._seen(t)
                held.append((cid, t, bytes(buf[pos + 31:end])))
                yield from self._release(held, final=False)
            elif op == MESSAGE_INDEX:
                self._message_index(buf, pos + 9, end)
            elif op == CHUNK_INDEX:
                r = _Reader(buf, pos + 9, end)
                t0, t1, off, length = r.u64(), r.u64(), r.u64(), r.u64()
                self.chunk_index.append((off, length, t0, t1))
            elif op == STATISTICS:
                self._statistics(buf, pos + 9, end)
            elif op == METADATA:
                r = _Reader(buf, pos + 9, end)
                name = r.string()
                self.metadata[name] = r.string_map()
            elif op == FOOTER:
                self.footer = buf[end:end + 8] == MAGIC and end + 8 == self.size
                if not self.footer:
                    self._note(Damage(end, self.size, "bytes after the footer"))
                break
            pos = end
        yield from self._release(held, final=True)
        for d in self.damage:
            self._index_lost(d)

    def _release(self, held: list[tuple[int, int, bytes]], *, final: bool
                 ) -> Iterator[tuple[int, int, bytes]]:
        """Yield held messages whose channel is known; at the end count the rest as lost."""
        if not held:
            return
        keep: list[tuple[int, int, bytes]] = []
        for cid, t, data in held:
            if cid in self.channels:
                self.recovered[cid] = self.recovered.get(cid, 0) + 1
                yield cid, t, data
            elif final:
                self.unresolved[cid] = self.unresolved.get(cid, 0) + 1
            else:
                keep.append((cid, t, data))
        held[:] = keep

    def _good_chunk(self, buf: mmap.mmap, pos: int, end: int,
                    held: list[tuple[int, int, bytes]]) -> Iterator[tuple[int, int, bytes]]:
        r = _Reader(buf, pos + 9, end)
        t0, t1, usize, crc = r.u64(), r.u64(), r.u64(), r.u32()
        comp = r.string()
        n = r.u64()
        try:
            data = _decompress(comp, r.raw(n), usize, partial=False)
            if len(data) != usize:
                raise _Bad(f"decompresses to {len(data)} bytes, not {usize}")
            if crc and zlib.crc32(data) != crc:
                raise _Bad("CRC of the chunk data does not match")
            recs, _ = self._chunk_records(data, t0, t1, partial=False)
        except _Bad as exc:
            self.chunks_bad += 1
            self._note(Damage(pos, end, f"corrupt chunk: {exc}", t0, t1))
            return
        self.chunks_ok += 1
        yield from self._emit(data, recs, held)

    def _emit(self, data: bytes, recs: list[tuple[int, int, int, int]],
              held: list[tuple[int, int, bytes]]) -> Iterator[tuple[int, int, bytes]]:
        msgs: list[tuple[int, int, bytes]] = []
        for op, a, b, t in recs:
            if op in (SCHEMA, CHANNEL):
                self._register(data, op, a + 9, b)
            elif op == MESSAGE:
                msgs.append((int(_U16.unpack_from(data, a + 9)[0]), t, data[a + 31:b]))
        msgs.sort(key=lambda m: m[1])  # a chunk's messages in log-time order, as readers do
        for m in msgs:
            self._seen(m[1])
        held.extend(msgs)
        yield from self._release(held, final=False)

    def _cut_chunk(self, buf: mmap.mmap, pos: int
                   ) -> tuple[Damage, bytes, list[tuple[int, int, int, int]]] | None:
        """A chunk cut off by the end of the file: its complete records, else None."""
        if pos + 9 > self.size or buf[pos] != CHUNK:
            return None
        if pos + 9 + int(_U64.unpack_from(buf, pos + 1)[0]) <= self.size:
            return None  # complete but corrupt: not a cut
        r = _Reader(buf, pos + 9, self.size)
        try:
            t0, t1, usize, _crc = r.u64(), r.u64(), r.u64(), r.u32()
            comp = r.string()
            if comp not in ("", "zstd", "lz4"):
                return None
            rest = min(r.u64(), self.size - r.pos)
            data = _decompress(comp, r.raw(rest), usize, partial=True)[:usize]
            recs, _ = self._chunk_records(data, t0, t1, partial=True)
        except _Bad:
            return None
        self.chunks_bad += 1
        last = max((t for op, _a, _b, t in recs if op == MESSAGE), default=None)
        return Damage(pos, self.size, "the file is cut off inside a chunk",
                      last if last is not None else t0, t1), data, recs

    def _message_index(self, buf: mmap.mmap, a: int, b: int) -> None:
        """Message index records after a lost chunk tell its topics and times."""
        dmg = self._lost_chunk
        if dmg is None:
            return
        cid = int(_U16.unpack_from(buf, a)[0])
        n = int(_U32.unpack_from(buf, a + 2)[0]) // 16
        if n == 0:
            return
        entries = np.frombuffer(buf, dtype="<u8", count=2 * n, offset=a + 6).reshape(n, 2)
        dmg.lost[cid] = dmg.lost.get(cid, 0) + n
        t0, t1 = int(entries[:, 0].min()), int(entries[:, 0].max())
        dmg.t_start = t0 if dmg.t_start is None else min(dmg.t_start, t0)
        dmg.t_end = t1 if dmg.t_end is None else max(dmg.t_end, t1)

    def _index_lost(self, dmg: Damage) -> None:
        """Times of a lost range from the summary's chunk index, when it covers it."""
        if dmg.t_start is not None:
            return
        hit = [(t0, t1) for off, length, t0, t1 in self.chunk_index
               if off < dmg.end and off + length > dmg.start]
        if hit:
            dmg.t_start = min(t for t, _ in hit)
            dmg.t_end = max(t for _, t in hit)

    def _statistics(self, buf: mmap.mmap, a: int, b: int) -> None:
        r = _Reader(buf, a, b)
        r.take(8 + 2 + 4 * 4 + 16)
        n = r.u32() // 10
        stats: dict[int, int] = {}
        for _ in range(n):
            cid = r.u16()
            stats[cid] = r.u64()
        self.statistics = stats


def plain_mcap_count(path: str | Path) -> int:
    """Messages a plain reader gets from ``path`` before its first error (the best of two)."""
    from mcap.reader import make_reader
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    best = 0
    n = 0
    try:
        with Path(path).open("rb") as fh:
            for rec in StreamReader(fh, record_size_limit=2**31).records:
                if isinstance(rec, Message):
                    n += 1
    except Exception:  # a plain reader stops at whatever error comes first
        pass
    best = max(best, n)
    n = 0
    try:
        with Path(path).open("rb") as fh:
            for _ in make_reader(fh).iter_messages(log_time_order=False):
                n += 1
    except Exception:
        pass
    return max(best, n)
