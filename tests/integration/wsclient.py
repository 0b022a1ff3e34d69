"""A Foxglove WebSocket client on the ``websockets`` package, written from the protocol
(subprotocol ``foxglove.sdk.v1``), not from the SDK's classes: what the viewer's tests
talk to it with."""

from __future__ import annotations

import json
import socket
import struct
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
# Server binary opcodes.
MESSAGE_DATA, TIME, SERVICE_RESPONSE, PLAYBACK_STATE = 1, 2, 3, 5
# Client binary opcodes.
CLIENT_MESSAGE, SERVICE_CALL, PLAYBACK_REQUEST = 1, 2, 3
PLAYING, PAUSED, ENDED = 0, 1, 3
INFO, WARNING, ERROR = 0, 1, 2


def free_port() -> int:
    """A TCP port nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def connected(port: int, proc: Any = None, timeout: float = 60.0,
              host: str = "127.0.0.1") -> Iterator[Client]:
    """A Client of the server on ``port``, retrying until it listens (or ``proc`` ended)."""
    end = time.monotonic() + timeout
    while True:
        try:
            ws = connect(f"ws://{host}:{port}", subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
                         open_timeout=5, max_size=None)
        except (OSError, TimeoutError):
            ended = proc is not None and _ended(proc)
            if ended or time.monotonic() > end:
                raise AssertionError(f"no Foxglove server on port {port}") from None
            time.sleep(0.2)
            continue
        with ws:
            assert ws.subprotocol == SUBPROTOCOL
            yield Client(ws)
        return


def _ended(proc: Any) -> bool:
    if isinstance(proc, subprocess.Popen):
        return proc.poll() is not None
    p = getattr(proc, "proc", None)
    return p is not None and p.poll() is not None


class Client:
    """Keeps what the server said: channels, frames, statuses, parameters, services."""

    def __init__(self, ws: ClientConnection) -> None:
        """Wrap a connected ``ws``."""
        self.ws = ws
        self.info: dict[str, Any] = {}
        self.channels: dict[str, dict[str, Any]] = {}
        self.subs: dict[int, str] = {}
        self.frames: dict[str, list[tuple[int, bytes]]] = {}
        self.statuses: list[tuple[int, str]] = []
        self.params: dict[str, Any] = {}
        self.param_log: list[tuple[float, str, Any, str | None]] = []  # (when, name, value, id)
        self.services: dict[str, dict[str, Any]] = {}
        self.responses: dict[int, dict[str, Any]] = {}
        self.failures: dict[int, str] = {}
        self.playback: list[dict[str, Any]] = []
        self.times: list[int] = []
        self.graph: dict[str, Any] = {"published": {}, "subscribed": {}}
        self.ops: list[str] = []  # the channel and session messages, in order, for failures
        self._call = 0
        self._client_channel = 0

    # -- reading --------------------------------------------------------------------

    def _handle(self, msg: str | bytes) -> None:
        if isinstance(msg, bytes):
            self._binary(msg)
            return
        m = json.loads(msg)
        op = m["op"]
        if op == "serverInfo":
            self.ops.append(f"serverInfo {m.get('sessionId')}")
            self.info = m
        elif op == "advertise":
            self.ops.append("advertise " + ", ".join(f"{c['topic']}={c['id']}"
                                                     for c in m["channels"]))
            again = []
            for ch in m["channels"]:
                old = self.channels.get(ch["topic"])
                self.channels[ch["topic"]] = ch
                if old is not None and old["id"] != ch["id"]:
                    again.append(ch["topic"])
            # A topic advertised anew under another id: subscribe to it again, as
            # Foxglove does.
            for sid, topic in self.subs.items():
                if topic in again:
                    self.send({"op": "subscribe", "subscriptions": [
                        {"id": sid, "channelId": self.channels[topic]["id"]}]})
        elif op == "unadvertise":
            self.ops.append(f"unadvertise {m['channelIds']}")
            gone = set(m["channelIds"])
            self.channels = {t: c for t, c in self.channels.items() if c["id"] not in gone}
        elif op == "status":
            self.statuses.append((m["level"], m["message"]))
            self._subscribe_again(m["message"])
        elif op == "parameterValues":
            now = time.monotonic()
            for p in m["parameters"]:
                self.params[p["name"]] = p.get("value")
                self.param_log.append((now, p["name"], p.get("value"), m.get("id")))
        elif op == "advertiseServices":
            for s in m["services"]:
                self.services[s["name"]] = s
        elif op == "serviceCallFailure":
            self.failures[m["callId"]] = m["message"]
        elif op == "connectionGraphUpdate":
            for t in m.get("publishedTopics", []):
                self.graph["published"][t["name"]] = sorted(t["publisherIds"])
            for t in m.get("subscribedTopics", []):
                self.graph["subscribed"][t["name"]] = sorted(t["subscriberIds"])
            for name in m.get("removedTopics", []):
                self.graph["published"].pop(name, None)
                self.graph["subscribed"].pop(name, None)

    def _binary(self, msg: bytes) -> None:
        op = msg[0]
        if op == MESSAGE_DATA:
            _, sub, log_time = struct.unpack_from("<BIQ", msg)
            if sub in self.subs:
                self.frames[self.subs[sub]].append((log_time, msg[13:]))
        elif op == TIME:
            self.times.append(struct.unpack_from("<Q", msg, 1)[0])
        elif op == SERVICE_RESPONSE:
            _sid, call, n = struct.unpack_from("<III", msg, 1)
            payload = msg[13 + n:]
            self.responses[call] = json.loads(payload)
        elif op == PLAYBACK_STATE:
            status, t, speed, seek, n = struct.unpack_from("<BQfBI", msg, 1)
            rid = msg[19:19 + n].decode() if n else None
            self.playback.append({"status": status, "t": t, "speed": speed,
                                  "did_seek": bool(seek), "request_id": rid})

    def read_for(self, seconds: float) -> None:
        """Read whatever comes for ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self._handle(self.ws.recv(timeout=left))
            except TimeoutError:
                break

    def until(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        """Read until ``cond()`` holds; fail naming ``what`` (and the statuses) if not."""
        end = time.monotonic() + timeout
        while not cond():
            left = end - time.monotonic()
            assert left > 0, (f"no {what} within {timeout:g} s (statuses: {self.statuses}; "
                              f"channel messages: {self.ops})")
            try:
                self._handle(self.ws.recv(timeout=min(left, 0.5)))
            except TimeoutError:
                continue

    def read_until_closed(self, timeout: float) -> None:
        """Read until the server closes the connection."""
        end = time.monotonic() + timeout
        try:
            while time.monotonic() < end:
                try:
                    self._handle(self.ws.recv(timeout=1.0))
                except TimeoutError:
                    continue
        except ConnectionClosed:
            return
        raise AssertionError(f"the server did not close within {timeout:g} s")

    # -- asking ---------------------------------------------------------------------

    def _subscribe_again(self, message: str) -> None:
        """The SDK's server sends a channel's advertisement before it enters the channel
        into the client's map (foxglove-sdk 0.30, ``ConnectedClient::advertise_channels``):
        a subscription sent straight back can find no channel. Send it again, as often
        as the server answers so; a channel that is really gone is never retried."""
        prefix = "Unknown channel ID: "
        if not message.startswith(prefix) or not message[len(prefix):].isdigit():
            return
        cid = int(message[len(prefix):])
        topic = next((t for t, c in self.channels.items() if c["id"] == cid), None)
        again = [{"id": sid, "channelId": cid} for sid, t in self.subs.items() if t == topic]
        if again:
            time.sleep(0.01)
            self.send({"op": "subscribe", "subscriptions": again})

    def send(self, obj: dict[str, Any] | str | bytes) -> None:
        """One message as it is (a dict goes as JSON text)."""
        self.ws.send(json.dumps(obj) if isinstance(obj, dict) else obj)

    def subscribe(self, names: list[str]) -> None:
        """Subscribe to the channels of ``names``."""
        subs = []
        for i, name in enumerate(names, start=len(self.subs) + 1):
            self.subs[i] = name
            self.frames[name] = []
            subs.append({"id": i, "channelId": self.channels[name]["id"]})
        self.send({"op": "subscribe", "subscriptions": subs})

    def get_parameters(self, names: list[str], rid: str = "get") -> None:
        """Ask for parameter values (every one when ``names`` is empty)."""
        self.send({"op": "getParameters", "parameterNames": names, "id": rid})

    def subscribe_parameters(self, names: list[str]) -> None:
        """Follow changes of ``names``."""
        self.send({"op": "subscribeParameterUpdates", "parameterNames": names})

    def set_parameters(self, values: dict[str, Any], rid: str = "set") -> None:
        """Set parameters by name."""
        self.send({"op": "setParameters", "id": rid,
                   "parameters": [{"name": k, "value": v} for k, v in values.items()]})

    def call(self, service: str, payload: bytes | dict[str, Any], timeout: float = 60.0,
             encoding: str = "json", service_id: int | None = None) -> dict[str, Any] | str:
        """Call a service; its JSON response, or the failure's message (a str)."""
        self._call += 1
        call = self._call
        sid = self.services[service]["id"] if service_id is None else service_id
        data = json.dumps(payload).encode() if isinstance(payload, dict) else payload
        enc = encoding.encode()
        self.send(struct.pack("<BIII", SERVICE_CALL, sid, call, len(enc)) + enc + data)
        self.until(lambda: call in self.responses or call in self.failures, timeout,
                   f"answer of {service}")
        return self.responses[call] if call in self.responses else self.failures[call]

    def playback_request(self, command: int, speed: float, seek: int | None,
                         rid: str) -> None:
        """A timeline request: play (0) or pause (1), speed, a seek time [ns] or None."""
        r = rid.encode()
        self.send(struct.pack("<BBfBQI", PLAYBACK_REQUEST, command, speed,
                              1 if seek is not None else 0, seek or 0, len(r)) + r)

    def advertise(self, topic: str, encoding: str, schema_name: str) -> int:
        """Advertise a client channel; its id."""
        self._client_channel += 1
        self.send({"op": "advertise", "channels": [{
            "id": self._client_channel, "topic": topic, "encoding": encoding,
            "schemaName": schema_name}]})
        return self._client_channel

    def publish(self, channel: int, data: bytes) -> None:
        """One message on a client channel."""
        self.send(struct.pack("<BI", CLIENT_MESSAGE, channel) + data)

    def errors(self) -> list[str]:
        """The error statuses so far."""
        return [m for level, m in self.statuses if level == ERROR]
