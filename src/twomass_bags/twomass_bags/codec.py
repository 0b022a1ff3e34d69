"""Fixed-layout CDR codec for the contract's JointState messages, whole runs at a time.

The bytes equal ``rosbags`` ``serialize_cdr`` (and what rclpy delivers from a raw
subscription); only the stamp and the ``position`` doubles change from one message
of a topic to the next, so a run is a template tiled with numpy.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ["JointStateCodec", "string_cdr", "typestore"]

CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: plain CDR, little endian


class _Cdr:
    """Just enough of a CDR (little endian) writer for the contract's fixed layouts."""

    def __init__(self) -> None:
        self.body = bytearray()

    def align(self, n: int) -> None:
        self.body += b"\x00" * (-len(self.body) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.body += struct.pack("<I", v)

    def string(self, s: str) -> None:
        data = s.encode()
        self.u32(len(data) + 1)
        self.body += data + b"\x00"


def _template(names: tuple[str, ...], frame_id: str) -> tuple[bytes, int]:
    """CDR of a JointState with zero stamp and values; returns (bytes, offset of position)."""
    w = _Cdr()
    w.body += struct.pack("<iI", 0, 0)  # header.stamp
    w.string(frame_id)
    w.u32(len(names))
    for n in names:
        w.string(n)
    w.u32(len(names))  # position
    w.align(8)
    offset = len(CDR_LE) + len(w.body)
    w.body += b"\x00" * (8 * len(names))
    w.u32(0)  # velocity
    w.u32(0)  # effort
    return CDR_LE + bytes(w.body), offset


def string_cdr(text: str) -> bytes:
    """CDR bytes of a std_msgs/String."""
    w = _Cdr()
    w.string(text)
    return CDR_LE + bytes(w.body)


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore (type hashes match rclpy's); built on first use only."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


class JointStateCodec:
    """Encode and decode JointState messages with fixed ``names`` and ``frame_id``."""

    def __init__(self, names: tuple[str, ...], frame_id: str = "") -> None:
        """Build the byte template of this layout."""
        self.names = tuple(names)
        self.frame_id = frame_id
        self.m = len(names)
        raw, self.offset = _template(self.names, frame_id)
        self.template = np.frombuffer(raw, dtype=np.uint8).copy()
        self.size = len(raw)

    def encode(self, stamps_ns: np.ndarray, values: np.ndarray) -> list[bytes]:
        """Serialise N messages: ``stamps_ns`` [N] int64, ``values`` [N, m] p.u."""
        flat = self.encode_rows(stamps_ns, values).tobytes()
        size = self.size
        return [flat[i * size:(i + 1) * size] for i in range(len(flat) // size)]

    def encode_rows(self, stamps_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Serialise N messages into an [N, size] uint8 array, one message a row."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        n = stamps.size
        rows = np.tile(self.template, (n, 1))
        sec, nsec = np.divmod(stamps, 1_000_000_000)
        rows[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
        rows[:, 8:12] = nsec.astype("<u4").view(np.uint8).reshape(n, 4)
        vals = np.ascontiguousarray(np.asarray(values, dtype="<f8").reshape(n, self.m))
        rows[:, self.offset:self.offset + 8 * self.m] = vals.view(np.uint8).reshape(n, -1)
        return rows

    def encode_one(self, stamp_ns: int, values: tuple[float, ...] | list[float]) -> bytes:
        """Serialise one message (the nodes' per-sample path)."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        out = bytearray(self.template.tobytes())
        struct.pack_into("<iI", out, 4, sec, nsec)
        struct.pack_into(f"<{self.m}d", out, self.offset, *values)
        return bytes(out)

    def matches(self, raw: bytes) -> bool:
        """True when ``raw`` has exactly this layout (same names, frame_id and sizes)."""
        return (len(raw) == self.size and raw[12:self.offset] == self.template[12:self.offset]
                .tobytes())

    def decode(self, raws: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
        """Decode messages of this layout into stamps [N] (ns) and values [N, m]."""
        n = len(raws)
        buf = np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(n, self.size)
        sec = buf[:, 4:8].copy().view("<i4").reshape(n).astype(np.int64)
        nsec = buf[:, 8:12].copy().view("<u4").reshape(n).astype(np.int64)
        vals = buf[:, self.offset:self.offset + 8 * self.m].copy().view("<f8")
        return sec * 1_000_000_000 + nsec, vals.reshape(n, self.m)
