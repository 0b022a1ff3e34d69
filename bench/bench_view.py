"""What the Foxglove viewer costs the rig: a lockstep run with and without it attached.

The graph of the shipped layout (docs/foxglove-layout.json): plant, reference,
controller fed back by nn_ff_opt, estimators nn_ff_opt and kalman, recorder, each its
own process, on scenario closed_loop (4000 samples at Ts = 1 ms, as fast as it goes).
"With the viewer" is the worst case: the viewer process runs beside the graph and a
Foxglove WebSocket client (in this process) subscribes to every channel it advertises,
to every parameter of the run and to the connection graph, as the shipped layout does:
every sample of every topic crosses DDS once more and goes out on the WebSocket, and
the viewer reads every node's parameters and follows the graph.

Runs alternate (without, with, without, ...) so that a change of the machine's load
hits both; the medians are compared. Prints both figures and their ratio.

Run with ``.venv/bin/python bench/bench_view.py [--runs 3] [--scenario closed_loop]``.
The machine has 2 cores that other work may share: the load average is printed too.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import tempfile
import threading
import time
from pathlib import Path

from twomass_bringup.launcher import run_graph
from twomass_cli.cmd_view import viewer_beside
from twomass_estimators import registry
from twomass_sim.runconfig import resolve


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Client(threading.Thread):
    """A Foxglove client that subscribes to every advertised channel and counts frames."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port, self.frames, self.channels, self.params = port, 0, 0, 0
        self._halt = threading.Event()

    def run(self) -> None:
        from websockets.exceptions import ConnectionClosed
        from websockets.sync.client import connect

        end = time.monotonic() + 60
        while True:
            try:
                ws = connect(f"ws://127.0.0.1:{self.port}",
                             subprotocols=["foxglove.sdk.v1"],  # type: ignore[list-item]
                             open_timeout=5, max_size=None)
                break
            except (OSError, TimeoutError):
                if time.monotonic() > end:
                    return
                time.sleep(0.2)
        with ws:
            ws.send(json.dumps({"op": "subscribeConnectionGraph"}))
            ws.send(json.dumps({"op": "getParameters", "parameterNames": [], "id": "all"}))
            asked = time.monotonic()
            try:
                while not self._halt.is_set():
                    if time.monotonic() - asked > 1.0:  # parameters of nodes found later
                        asked = time.monotonic()
                        ws.send(json.dumps({"op": "getParameters", "parameterNames": [],
                                            "id": "all"}))
                    try:
                        msg = ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
                    if isinstance(msg, bytes):
                        self.frames += 1
                        continue
                    m = json.loads(msg)
                    if m.get("op") == "parameterValues":
                        names = [p["name"] for p in m["parameters"]]
                        if m.get("id"):  # the answer to getParameters: every one
                            self.params = max(self.params, len(names))
                            ws.send(json.dumps({"op": "subscribeParameterUpdates",
                                                "parameterNames": names}))
                    elif m.get("op") == "advertise":
                        subs = [{"id": c["id"], "channelId": c["id"]} for c in m["channels"]]
                        self.channels += len(subs)
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            except ConnectionClosed:
                pass

    def stop(self) -> None:
        """End the client."""
        self._halt.set()
        self.join(timeout=10)


def _run(scenario: str, ests: tuple[str, ...], work: Path, tag: str, view: bool
         ) -> tuple[float, int, int, int]:
    """One lockstep run: (wall s, frames the client got, channels and parameters it
    subscribed to)."""
    cfg = resolve(scenario=scenario, plant="rig", feedback=ests[0], estimators=ests)
    bag = str(work / f"{tag}.bag")
    if not view:
        res = run_graph(cfg, scenario=scenario, record=bag, say=lambda _s: None)
        frames = channels = params = 0
    else:
        port = _free_port()
        with viewer_beside("127.0.0.1", port):
            client = _Client(port)
            client.start()
            res = run_graph(cfg, scenario=scenario, record=bag, say=lambda _s: None)
            client.stop()
        frames, channels, params = client.frames, client.channels, client.params
    if res.code != 0:
        raise SystemExit(f"bench_view: {tag}: {res.message} (logs {res.logs})")
    return res.wall, frames, channels, params


def main() -> None:
    """Alternate runs without and with the viewer; print the medians and their ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="closed_loop")
    ap.add_argument("--runs", type=int, default=3, help="runs of each kind (default 3)")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 100))
    have = registry.available()
    ests = tuple(e for e in ("nn_ff_opt", "kalman") if e in have) or ("kalman",)
    work = Path(tempfile.mkdtemp(prefix="bench-view-"))
    print(f"graph: plant, reference, controller (feedback {ests[0]}), estimators "
          f"{', '.join(ests)}, recorder; lockstep, scenario {args.scenario}, preset rig")
    print(f"load average before: {_load()} (2 cores)")
    walls: dict[bool, list[float]] = {False: [], True: []}
    for i in range(args.runs):
        for view in (False, True):
            wall, frames, channels, params = _run(args.scenario, ests, work,
                                                  f"{i}_{int(view)}", view)
            walls[view].append(wall)
            extra = (f", client got {frames} frames on {channels} channels, followed "
                     f"{params} parameters" if view else "")
            print(f"   run {i + 1} {'with' if view else 'without':7s} viewer: {wall:6.2f} s"
                  f"{extra}  load {_load()}", flush=True)
    without, with_ = statistics.median(walls[False]), statistics.median(walls[True])
    print(f"\nlockstep run without the viewer: {without:.2f} s (median of {args.runs})")
    print(f"lockstep run with the viewer:    {with_:.2f} s (median of {args.runs}), "
          f"{(with_ / without - 1) * 100:+.1f} %")
    print(f"load average after: {_load()}; bags in {work}")


if __name__ == "__main__":
    main()
