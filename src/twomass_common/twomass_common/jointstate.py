"""Fixed-layout CDR codec for the contract's JointState messages, whole runs at a time.

The bytes equal ``rosbags`` ``serialize_cdr`` (and what rclpy delivers from a raw
subscription); only the stamp and the ``position`` doubles change from one message
of a topic to the next, so a run is a template tiled with numpy.
"""

from __future__ import annotations

import struct
from functools import lru_cache

import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

__all__ = ["JointStateCodec", "typestore"]

_SENTINEL = 1.2345678901234567e-300


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore (type hashes match rclpy's)."""
    return get_typestore(Stores.ROS2_JAZZY)


class JointStateCodec:
    """Encode and decode JointState messages with fixed ``names`` and ``frame_id``."""

    def __init__(self, names: tuple[str, ...], frame_id: str = "") -> None:
        """Build the byte template of this layout."""
        self.names = tuple(names)
        self.frame_id = frame_id
        ts = typestore()
        js = ts.types["sensor_msgs/msg/JointState"]
        hdr = ts.types["std_msgs/msg/Header"]
        tm = ts.types["builtin_interfaces/msg/Time"]
        m = len(names)
        probe = np.array([_SENTINEL * (i + 2) for i in range(m)])
        msg = js(header=hdr(stamp=tm(sec=0, nanosec=0), frame_id=frame_id),
                 name=list(names), position=probe, velocity=np.empty(0), effort=np.empty(0))
        raw = bytes(ts.serialize_cdr(msg, js.__msgtype__))
        self.offset = raw.find(probe.astype("<f8").tobytes()) if m else len(raw) - 12
        if self.offset < 0:
            raise RuntimeError("JointState layout not found in its own CDR bytes")
        self.template = np.frombuffer(raw, dtype=np.uint8).copy()
        self.size = len(raw)
        self.m = m

    def encode(self, stamps_ns: np.ndarray, values: np.ndarray) -> list[bytes]:
        """Serialise N messages: ``stamps_ns`` [N] int64, ``values`` [N, m] p.u."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        n = stamps.size
        rows = np.tile(self.template, (n, 1))
        sec, nsec = np.divmod(stamps, 1_000_000_000)
        rows[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
        rows[:, 8:12] = nsec.astype("<u4").view(np.uint8).reshape(n, 4)
        vals = np.ascontiguousarray(np.asarray(values, dtype="<f8").reshape(n, self.m))
        rows[:, self.offset:self.offset + 8 * self.m] = vals.view(np.uint8).reshape(n, -1)
        flat = rows.tobytes()
        size = self.size
        return [flat[i * size:(i + 1) * size] for i in range(n)]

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
