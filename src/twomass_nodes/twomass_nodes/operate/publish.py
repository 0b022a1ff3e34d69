"""A client's manual speed setpoint on ``/twomass/reference`` (``--allow-publish`` only).

A client advertises ``/twomass/reference`` (encoding ``json`` or ``cdr``) and sends
``{"w_ref": 0.3}`` (or a JointState: ``{"name": ["w_ref"], "position": [0.3]}``) in
per unit. Only in a real-time run: lockstep is paced by the plant's clock and takes its
reference from the reference node sample by sample. The first setpoint sets the
reference node's ``follow_scenario`` to false (so its scenario no longer overwrites the
setpoint every period; set it true again to go back). The viewer publishes the
setpoint stamped with the newest sample time it has seen. The plant's command
watchdog and the converter's torque limit me_max act on what follows as on any
command: the viewer moves the reference only, never the torque.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import foxglove
from sensor_msgs.msg import JointState

from twomass_bags.codec import JointStateCodec
from twomass_common import topics
from twomass_nodes.operate.access import Access

__all__ = ["W_REF_MAX", "SetpointPublisher", "decode_setpoint"]

W_REF_MAX = 1.5  # p.u.: a setpoint beyond it is refused (1 = nominal speed)
RATE = 100.0  # setpoints a second per channel, on average; beyond it they are dropped
BURST = 20  # setpoints a channel may send at once
Status = Callable[[str, "foxglove.websocket.StatusLevel"], None]


def decode_setpoint(encoding: str, data: bytes) -> float:
    """w_ref of one client message; ValueError naming what was expected."""
    if encoding == "cdr":
        from rclpy.serialization import deserialize_message

        try:
            msg: Any = deserialize_message(data, JointState)
        except Exception:
            raise ValueError("not a sensor_msgs/msg/JointState in CDR") from None
        position = list(msg.position)
    else:
        try:
            obj = json.loads(data)
        except (ValueError, UnicodeDecodeError):
            raise ValueError('not JSON (expected {"w_ref": 0.3})') from None
        if isinstance(obj, dict) and "w_ref" in obj:
            position = [obj["w_ref"]]
        elif isinstance(obj, dict) and isinstance(obj.get("position"), list):
            position = obj["position"]
        else:
            raise ValueError('expected {"w_ref": 0.3} or a JointState with position [w_ref]')
    if len(position) != 1 or isinstance(position[0], bool) \
            or not isinstance(position[0], (int, float)):
        raise ValueError("expected one number, w_ref in p.u.")
    w = float(position[0])
    if not math.isfinite(w) or abs(w) > W_REF_MAX:
        raise ValueError(f"w_ref {w:g}: expected a finite speed within +-{W_REF_MAX:g} p.u.")
    return w


class SetpointPublisher:
    """Takes client channels of /twomass/reference and publishes their setpoints."""

    def __init__(self, publish: Callable[[bytes], None], access: Access, status: Status, *,
                 mode: Callable[[], str | None], stamp: Callable[[], int],
                 leave_scenario: Callable[[], None]) -> None:
        """``publish`` sends CDR on /twomass/reference; ``mode`` is the run's (lockstep,
        realtime); ``leave_scenario`` stops the reference node's own w_ref (once)."""
        self._publish, self._access, self._status = publish, access, status
        self._mode, self._stamp, self._leave = mode, stamp, leave_scenario
        self._channels: dict[tuple[int, int], str] = {}
        self._bucket: dict[tuple[int, int], tuple[float, float]] = {}  # (tokens, when)
        self._codec = JointStateCodec(topics.REFERENCE_NAMES)
        self._left_scenario = False
        self._lock = threading.Lock()

    def advertise(self, client: int, channel: Any) -> None:
        """A client offers a channel: taken if it is /twomass/reference in JSON or CDR."""
        error = foxglove.websocket.StatusLevel.Error
        if channel.topic != topics.REFERENCE:
            self._status(f"publish {channel.topic} refused: a client may publish "
                         f"{topics.REFERENCE} only", error)
            return
        why = self._access.refusal(client, f"publish {channel.topic}")
        if why:
            self._status(why, error)
            return
        if channel.encoding not in ("json", "cdr"):
            self._status(f"publish {channel.topic} refused: encoding {channel.encoding!r} "
                         "(expected json or cdr)", error)
            return
        with self._lock:
            self._channels[(client, channel.id)] = channel.encoding

    def unadvertise(self, client: int, channel_id: int) -> None:
        """The client withdrew the channel."""
        with self._lock:
            self._channels.pop((client, channel_id), None)
            self._bucket.pop((client, channel_id), None)

    def data(self, client: int, channel_id: int, data: bytes) -> None:
        """One setpoint: checked, then published (a bad one gets a status, once per kind)."""
        key = (client, channel_id)
        with self._lock:
            encoding = self._channels.get(key)
            if encoding is None:
                return  # not taken (said so at advertise)
            # A token bucket: a person's bursts pass, a flood is dropped.
            now = time.monotonic()
            tokens, then = self._bucket.get(key, (float(BURST), now))
            tokens = min(float(BURST), tokens + (now - then) * RATE)
            if tokens < 1.0:
                self._bucket[key] = (tokens, now)
                return
            self._bucket[key] = (tokens - 1.0, now)
        error = foxglove.websocket.StatusLevel.Error
        mode = self._mode()
        if mode != "realtime":
            self._status(f"setpoint refused: the run is {mode or 'not known yet'} (a client "
                         "may set w_ref in a real-time run only)", error)
            return
        try:
            w = decode_setpoint(encoding, data)
        except ValueError as exc:
            self._status(f"setpoint on {topics.REFERENCE} refused: {exc}", error)
            return
        if not self._left_scenario:
            self._left_scenario = True
            self._leave()
            self._status("manual setpoint: /reference.follow_scenario set to false (set it "
                         "true to play the scenario's w_ref again)",
                         foxglove.websocket.StatusLevel.Info)
        self._publish(self._codec.encode_one(self._stamp(), (w,)))
