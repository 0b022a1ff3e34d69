"""The contract's JointState on the wire: raw bytes out, raw bytes in, no rclpy messages.

Publishing ``bytes`` from the fixed-layout codec and decoding raw subscriptions with it
skips rclpy's message conversion on every sample (docs/platform.md).
"""

from __future__ import annotations

import struct
from typing import Any

from twomass_bags.codec import JointStateCodec, typestore
from twomass_common import topics
from twomass_common.errors import BagError

__all__ = ["JointStateReader", "clock_bytes", "clock_stamp", "stamp_ns"]

_STAMP = struct.Struct("<iI")


def stamp_ns(raw: bytes) -> int:
    """header.stamp of a raw JointState (or Clock) message in ns."""
    sec, nsec = _STAMP.unpack_from(raw, 4)
    return sec * 1_000_000_000 + nsec


clock_stamp = stamp_ns  # rosgraph_msgs/Clock is a bare Time after the CDR header


def clock_bytes(t_ns: int) -> bytes:
    """CDR bytes of a rosgraph_msgs/Clock at ``t_ns``."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return b"\x00\x01\x00\x00" + _STAMP.pack(sec, nsec)


class JointStateReader:
    """Pick the signals ``names`` out of raw JointStates, whatever their frame_id."""

    def __init__(self, names: tuple[str, ...], topic: str = "") -> None:
        """Read the signals ``names`` (in this order) from messages on ``topic``."""
        self.names = tuple(names)
        self.topic = topic
        # size -> [(codec, bytes 12..offset that identify the layout, struct of the
        # doubles, index of each wanted name)]
        self._layouts: dict[int, list[tuple[JointStateCodec, bytes, struct.Struct,
                                            tuple[int, ...]]]] = {}
        self.frame_id = ""
        # The first deserialisation of a type generates rosbags' code for it (~0.2 s):
        # pay that now, and know the plain layout (empty frame_id) from the start.
        self._learn(JointStateCodec(self.names).encode_one(0, [0.0] * len(self.names)))

    def _learn(self, raw: bytes) -> tuple[JointStateCodec, bytes, struct.Struct,
                                          tuple[int, ...]]:
        """Learn the layout of a message not seen before."""
        msg: Any = typestore().deserialize_cdr(raw, topics.JOINT_STATE)
        have = tuple(msg.name)
        missing = [n for n in self.names if n not in have]
        if missing or len(msg.position) != len(have):
            raise BagError(f"{self.topic or 'JointState'}: expected signals "
                           f"{list(self.names)} in 'position', got names {list(have)} with "
                           f"{len(msg.position)} positions")
        codec = JointStateCodec(have, msg.header.frame_id)
        entry = (codec, codec.template[12:codec.offset].tobytes(),
                 struct.Struct(f"<{len(have)}d"), tuple(have.index(n) for n in self.names))
        self._layouts.setdefault(len(raw), []).append(entry)
        return entry

    def read(self, raw: bytes) -> tuple[int, tuple[float, ...]]:
        """Return (stamp [ns], values of ``names``); ``frame_id`` is left in the reader."""
        for entry in self._layouts.get(len(raw), ()):
            if raw[12:entry[0].offset] == entry[1]:
                break
        else:
            entry = self._learn(raw)
        codec, _, doubles, index = entry
        self.frame_id = codec.frame_id
        values = doubles.unpack_from(raw, codec.offset)
        return stamp_ns(raw), tuple(values[i] for i in index)
