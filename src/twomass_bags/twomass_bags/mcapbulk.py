"""Bulk writing of whole runs into a rosbags MCAP bag: the simulator's fast path.

rosbags writes one message per Python call (about 6 us each here); a simulated run is
known whole in advance and every message of a topic has the same size, so the MCAP
message records of many samples are laid out with numpy and handed to the rosbags
storage writer chunk by chunk. Chunks are bounded (at most 1 s of samples and at most
1 MiB), so a damaged chunk costs at most a second of a run, and every chunk written here
carries the CRC32 of its data (rosbags writes 0 = none), so a repair can tell an intact
chunk from a damaged one that still decompresses. This leans on the internals of the
pinned rosbags 0.11.9 (``McapWriter.chunk``, ``close_chunk``); ``supported()`` checks them,
and callers fall back to the one-message-at-a-time path when they are not there.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Sequence
from io import BytesIO

import numpy as np
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk

__all__ = ["CHUNK_NS", "install_crc", "supported", "write_samples"]

_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, record length, channel, sequence, log and publish time
_CHUNK_BYTES = 1 << 20  # what rosbags uses: close a chunk past 1 MiB
CHUNK_NS = 1_000_000_000  # and at most 1 s of samples in one chunk


def supported(writer: Writer) -> bool:
    """Whether ``writer`` is an MCAP writer whose internals this module knows."""
    st = getattr(writer, "storage", None)
    return (isinstance(st, McapWriter) and hasattr(st, "chunk") and hasattr(st, "close_chunk")
            and hasattr(st.chunk, "bio") and hasattr(st.chunk, "msgs")
            and hasattr(st, "chunks") and hasattr(st, "compressor")
            and hasattr(writer, "counts"))


def install_crc(writer: Writer) -> None:
    """Make ``writer``'s MCAP storage close every chunk through ``_close_chunk`` (with CRC)."""
    st = getattr(writer, "storage", None)
    if supported(writer) and isinstance(st, McapWriter):
        st.close_chunk = lambda: _close_chunk(st)  # type: ignore[method-assign]


def _record(op: int, body: bytes) -> bytes:
    return bytes([op]) + struct.pack("<Q", len(body)) + body


def _close_chunk(st: McapWriter) -> None:
    """``McapWriter.close_chunk`` with the message indexes packed by numpy.

    The records are laid out as rosbags writes them (Chunk, Message Index, and the Chunk
    Index kept for the summary) with one difference: the chunk carries the CRC32 of its
    uncompressed data, which MCAP readers check and rosbags leaves 0.
    """
    chunk = st.chunk
    data = chunk.bio.getvalue()
    compressed = st.compressor(data)
    comp = st.compression.encode()
    body = (struct.pack("<QQQI", chunk.message_start_time, chunk.message_end_time, len(data),
                        zlib.crc32(data))
            + struct.pack("<I", len(comp)) + comp + struct.pack("<Q", len(compressed))
            + compressed)
    chunk_start = st.bio.tell()
    st.bio.write(_record(0x06, body))
    chunk_end = st.bio.tell()
    offsets: list[tuple[int, int]] = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, st.bio.tell()))
        entries = np.asarray(msgs, dtype="<u8").reshape(-1, 2)
        st.bio.write(_record(0x07, struct.pack("<HI", cid, entries.size * 8)
                             + entries.tobytes()))
    index = BytesIO()
    index.write(struct.pack("<QQQQI", chunk.message_start_time, chunk.message_end_time,
                            chunk_start, chunk_end - chunk_start, len(offsets) * 10))
    for cid, offset in offsets:
        index.write(struct.pack("<HQ", cid, offset))
    index.write(struct.pack("<Q", st.bio.tell() - chunk_end))
    index.write(struct.pack("<I", len(comp)) + comp)
    index.write(struct.pack("<QQ", len(compressed), len(data)))
    st.chunks.append(index)
    st.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


def write_samples(writer: Writer, conns: Sequence[Connection], t_ns: np.ndarray,
                  rows: Sequence[np.ndarray]) -> None:
    """Write sample k of every connection at log time ``t_ns[k]``, samples in time order.

    ``rows[c]`` is an [n, size_c] uint8 array: message k of connection c in row k.
    """
    st = writer.storage
    assert isinstance(st, McapWriter)
    n = int(t_ns.size)
    if n == 0:
        return
    sizes = [r.shape[1] for r in rows]
    per = [_HEADER + s for s in sizes]
    stride = sum(per)
    recs = np.zeros((n, stride), dtype=np.uint8)
    t8 = np.asarray(t_ns, dtype="<u8").view(np.uint8).reshape(n, 8)
    starts = np.cumsum([0, *per[:-1]])
    for c, (conn, r, size, start) in enumerate(zip(conns, rows, sizes, starts, strict=True)):
        rec = recs[:, start:start + per[c]]
        rec[:, 0] = 0x05  # MCAP Message record
        rec[:, 1:9] = np.frombuffer(int(per[c] - 9).to_bytes(8, "little"), dtype=np.uint8)
        rec[:, 9:11] = np.frombuffer(int(conn.id).to_bytes(2, "little"), dtype=np.uint8)
        rec[:, 15:23] = t8
        rec[:, 23:31] = t8
        rec[:, 31:31 + size] = r
    times = [int(t) for t in t_ns]
    a = 0
    while a < n:
        chunk = st.chunk
        base = chunk.bio.tell()
        # Rows that fit the open chunk: 1 MiB, and 1 s from its first message.
        t_first = min(chunk.message_start_time, times[a])
        b = min(n, a + max(1, (_CHUNK_BYTES - base) // stride),
                int(np.searchsorted(t_ns, t_first + CHUNK_NS, side="left")))
        if b <= a and base:  # the open chunk is full already
            _close_chunk(st)
            continue
        b = max(b, a + 1)
        chunk.bio.write(recs[a:b].tobytes())
        for c, conn in enumerate(conns):
            offs = range(base + int(starts[c]), base + int(starts[c]) + (b - a) * stride, stride)
            chunk.msgs[conn.id].extend(zip(times[a:b], offs, strict=True))
        chunk.message_start_time = min(chunk.message_start_time, times[a])
        chunk.message_end_time = max(chunk.message_end_time, times[b - 1])
        if b < n:  # full: the next rows start a new chunk
            _close_chunk(st)
        a = b
    st.message_start_time = min(st.message_start_time, times[0])
    st.message_end_time = max(st.message_end_time, times[-1])
    for conn in conns:
        st.channel_stats[conn.id] += n
        writer.counts[conn.id] += n
    writer.min_timestamp = min(writer.min_timestamp, times[0])
    writer.max_timestamp = max(writer.max_timestamp, times[-1])
