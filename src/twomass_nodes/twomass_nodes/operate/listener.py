"""The SDK's server callbacks, routed to the parts that answer them; statuses, rate-limited.

Every callback runs on a thread of the SDK. Whatever a client sends (an unknown
parameter, a wrong type, malformed JSON, a flood), the callback ends with an answer or a
status, never with an exception: the viewer and the run go on.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import foxglove
from foxglove.websocket import StatusLevel

from twomass_nodes.operate.access import Access

__all__ = ["Listener", "StatusSink"]

_WINDOW = 1.0  # s
_PER_WINDOW = 20  # statuses per window; the rest are counted in one line


class StatusSink:
    """Status messages to every client (and errors to stderr), at most 20 a second."""

    def __init__(self, server: Callable[[], Any]) -> None:
        """``server`` gives the WebSocket server, or None before it runs."""
        self._server = server
        self._lock = threading.Lock()
        self._start = time.monotonic()
        self._sent = 0
        self._dropped = 0

    def __call__(self, message: str, level: StatusLevel = StatusLevel.Info) -> None:
        """Send ``message``, unless the window's share is spent (then it is counted)."""
        now = time.monotonic()
        with self._lock:
            if now - self._start >= _WINDOW:
                dropped, self._dropped, self._sent, self._start = self._dropped, 0, 0, now
                if dropped:
                    self._send(f"{dropped} more status messages in the last second were "
                               "left out", StatusLevel.Warning)
            if self._sent >= _PER_WINDOW:
                self._dropped += 1
                return
            self._sent += 1
            self._send(message, level)

    def _send(self, message: str, level: StatusLevel) -> None:
        if level != StatusLevel.Info:
            print(f"twomass view: {message}", file=sys.stderr, flush=True)
        server = self._server()
        if server is not None:
            server.publish_status(message, level)


def _guarded(default: Any = None) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """A callback that reports its own fault as a status instead of raising into the SDK."""
    def wrap(fn: Callable[..., Any]) -> Callable[..., Any]:
        def run(self: Listener, *args: Any, **kwargs: Any) -> Any:
            try:
                return fn(self, *args, **kwargs)
            except Exception as exc:  # a fault of ours: said, and the viewer goes on
                self.status(f"internal error in {fn.__name__}: {type(exc).__name__}: {exc}",
                            StatusLevel.Error)
                return default() if callable(default) else default
        run.__name__ = fn.__name__
        return run
    return wrap


class Listener:
    """Implements the SDK's ``ServerListener`` protocol for the viewer."""

    def __init__(self, status: StatusSink, access: Access, *, params: Any, publisher: Any,
                 playback: Any, graph_wanted: Callable[[bool], None]) -> None:
        """The parts (None: that capability is off)."""
        self.status, self.access = status, access
        self.params, self.publisher, self.playback = params, publisher, playback
        self._graph_wanted = graph_wanted
        self._seen: set[int] = set()
        self._lock = threading.Lock()

    def _hello(self, client: Any) -> None:
        """A client seen for the first time hears the access notice (read-only, token)."""
        with self._lock:
            if client.id in self._seen:
                return
            self._seen.add(client.id)
        notice = self.access.notice()
        if notice:
            self.status(notice, StatusLevel.Warning if self.access.read_only
                        else StatusLevel.Info)

    @_guarded()
    def on_subscribe(self, client: Any, channel: Any) -> None:
        """Nothing to do here: the viewer follows the channels' sinks itself."""
        self._hello(client)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """Nothing to do (the channel's reader goes when no sink is left)."""

    @_guarded()
    def on_client_advertise(self, client: Any, channel: Any) -> None:
        """A client channel: only /twomass/reference is taken (``--allow-publish``)."""
        self._hello(client)
        if self.publisher is None:
            self.status(f"publish {channel.topic} refused: client publishing is off (start "
                        "the viewer with --allow-publish)", StatusLevel.Error)
            return
        self.publisher.advertise(client.id, channel)

    @_guarded()
    def on_client_unadvertise(self, client: Any, client_channel_id: int) -> None:
        """The client withdrew a channel."""
        if self.publisher is not None:
            self.publisher.unadvertise(client.id, client_channel_id)

    @_guarded()
    def on_message_data(self, client: Any, client_channel_id: int, data: bytes) -> None:
        """One message on a client channel."""
        if self.publisher is not None:
            self.publisher.data(client.id, client_channel_id, data)

    @_guarded(default=list)
    def on_get_parameters(self, client: Any, param_names: list[str],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        """Values from the cache (every parameter when no names are given)."""
        self._hello(client)
        result: list[foxglove.Parameter] = self.params.get(list(param_names))
        return result

    @_guarded(default=list)
    def on_set_parameters(self, client: Any, parameters: list[foxglove.Parameter],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        """Each set through its node; the values as they are afterwards."""
        self._hello(client)
        result: list[foxglove.Parameter] = self.params.set(client.id, list(parameters))
        return result

    def on_parameters_subscribe(self, param_names: list[str]) -> None:
        """The SDK keeps the subscriptions; values go out on every change anyway."""

    def on_parameters_unsubscribe(self, param_names: list[str]) -> None:
        """See on_parameters_subscribe."""

    @_guarded()
    def on_connection_graph_subscribe(self) -> None:
        """Start following the graph (never publish from here: the SDK would deadlock)."""
        self._graph_wanted(True)

    @_guarded()
    def on_connection_graph_unsubscribe(self) -> None:
        """No client follows the graph any more."""
        self._graph_wanted(False)

    @_guarded()
    def on_playback_control_request(self, playback_control_request: Any) -> Any:
        """Timeline of ``bag play --view``: relayed to the player."""
        if self.playback is None:
            return None
        return self.playback.request(playback_control_request)
