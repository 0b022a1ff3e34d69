"""Foxglove's timeline on ``twomass bag play --view``: pause, resume, seek and speed.

The player (another process) plays the bag; the viewer only relays. A timeline request
becomes one SetParameters call on the player node (``paused``, ``rate``, ``seek_to``,
each checked by the player, docs/bags.md); the player's ``~/state`` (JSON: position,
status, rate) comes back as the server's time (``broadcast_time``) and, on a change of
status or speed, as the playback state. The messages themselves are forwarded as
always, the bytes the player published, so a seek or a speed changes only when they
go out, never what they hold.
"""

from __future__ import annotations

import json
import threading
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any

import foxglove
from foxglove.websocket import PlaybackCommand, PlaybackState, PlaybackStatus
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter

from twomass_common.errors import ConfigError
from twomass_nodes.operate.access import Access
from twomass_nodes.operate.worker import Busy, RosWorker
from twomass_nodes.paramclient import parameter_client, wait_for

__all__ = ["PLAYER", "PLAYER_STATE", "Playback"]

PLAYER = "/twomass_player"
PLAYER_STATE = f"{PLAYER}/state"
_ANSWER = 3.0  # s for the player to take a request
_STATUS = {"playing": PlaybackStatus.Playing, "paused": PlaybackStatus.Paused,
           "ended": PlaybackStatus.Ended}


def _set(node: Node, ex: Executor, values: list[Parameter]) -> list[str]:
    """Worker: set ``values`` on the player at once; the reasons of refusals."""
    client = parameter_client(node, PLAYER, _ANSWER)
    res = wait_for(ex, client.set_parameters(values), _ANSWER, f"{PLAYER} set")
    return [r.reason for r in res.results if not r.successful]


class Playback:
    """Relays timeline requests to the player and the player's state to the clients."""

    def __init__(self, worker: RosWorker, access: Access,
                 server: Any, status: Any) -> None:
        """``server`` is a callable giving the WebSocket server (or None before it runs)."""
        self._worker, self._access, self._server, self._status = worker, access, server, status
        self._lock = threading.Lock()
        self.t = 0
        self.state = "paused"
        self.rate = 1.0
        self._sent: tuple[str, float] | None = None

    def _now(self, did_seek: bool = False) -> PlaybackState:
        with self._lock:
            # status, current_time, playback_speed, did_seek, request_id (the SDK sets it)
            return PlaybackState(_STATUS.get(self.state, PlaybackStatus.Paused), self.t,
                                 self.rate, did_seek, None)

    def on_state(self, raw: str) -> None:
        """The player's ``~/state`` (main thread): time to every client, a change of
        status or speed as the playback state."""
        try:
            rec = json.loads(raw)
            t, state, rate = int(rec["t"]), str(rec["status"]), float(rec["rate"])
        except (ValueError, KeyError, TypeError):
            return
        with self._lock:
            self.t, self.state, self.rate = t, state, rate
        server = self._server()
        if server is None:
            return
        server.broadcast_time(t)
        if self._sent != (state, rate):
            self._sent = (state, rate)
            server.broadcast_playback_state(self._now())

    def request(self, req: Any) -> PlaybackState:
        """A client's timeline request (an SDK thread): the state to answer with."""
        # The SDK does not say which client asks: a token cannot be checked here, only
        # the read-only rule (a bag's playback moves no rig).
        if self._access.read_only:
            self._status("playback control refused: read-only viewer (network address "
                         "without --allow-control)", foxglove.websocket.StatusLevel.Error)
            return self._now()
        values = [Parameter("paused", value=req.playback_command == PlaybackCommand.Pause)]
        speed = float(req.playback_speed)
        if speed > 0:
            values.append(Parameter("rate", value=speed))
        if req.seek_time is not None:
            values.append(Parameter("seek_to", value=int(req.seek_time)))
        try:
            refused = self._worker.call(lambda node, ex: _set(node, ex, values), _ANSWER * 2)
        except (ConfigError, Busy) as exc:
            refused = [str(exc)]
        except FutureTimeout:
            refused = [f"{PLAYER} did not answer within {_ANSWER * 2:g} s"]
        for why in refused:
            self._status(f"playback: {why}", foxglove.websocket.StatusLevel.Error)
        state = self._now()
        if not refused:
            paused = req.playback_command == PlaybackCommand.Pause
            with self._lock:
                if speed > 0:
                    self.rate = speed
                if req.seek_time is not None:
                    self.t = int(req.seek_time)
                # Play at the end stays ended until a seek (the player waits there).
                if paused or self.state != "ended" or req.seek_time is not None:
                    self.state = "paused" if paused else "playing"
            state = self._now(did_seek=req.seek_time is not None)
        return state
