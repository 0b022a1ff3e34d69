"""Operating the rig from Foxglove: parameters, services, the connection graph, the
timeline of a played bag and bad input, through a real WebSocket client."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import BIN, KEEP_PACE, run_cli
from twomass_bags.bagio import open_reader, read_events, read_run
from twomass_common import topics
from twomass_testing import GraphProcess, RosClient

pytest.importorskip("websockets")
from tests.integration.wsclient import PAUSED, Client, connected, free_port

# Lockstep at wall-clock speed: long enough to switch while it runs, short for a test.
RUN = """\
name: operate_run
duration: {duration}
w_ref: {{interp: linear, points: [[0.0, 0.0], [0.3, 0.5], [2.0, 0.5]]}}
mL: {{interp: step, points: [[0.0, 0.0], [1.0, 0.3]]}}
"""


def _scenario(tmp_path: Path, duration: float) -> Path:
    path = tmp_path / "operate.yaml"
    path.write_text(RUN.format(duration=duration))
    return path


def _params(client: Client, names: list[str], timeout: float = 60.0) -> None:
    """Ask for every parameter until ``names`` are among them (nodes are read as found)."""
    end = time.monotonic() + timeout
    while not all(n in client.params for n in names):
        assert time.monotonic() < end, f"parameters {names} not offered: {sorted(client.params)}"
        client.get_parameters([])
        client.read_for(0.5)


def test_feedback_set_from_foxglove_switches_at_one_sample_bumpless(
        launch_graph: Any, ros_client: RosClient, tmp_path: Path) -> None:
    """/controller.feedback set to kalman in the Parameters panel while a lockstep run
    goes: the bag shows one change none -> kalman at one sample, bumpless, every sample
    there, as with ``twomass use``; a change made elsewhere (a plain rclpy client)
    reaches the subscribed client within 0.5 s."""
    bag, port = tmp_path / "swap.bag", free_port()
    g: GraphProcess = launch_graph(
        "--scenario", str(_scenario(tmp_path, 5.0)), "--plant", "rig", "--feedback", "none",
        "--estimators", "kalman", "--rate", "1", "--record", str(bag), "--view",
        "--view-port", str(port))
    meas = ros_client.record(topics.MEASUREMENT, topics.MEASUREMENT_NAMES)
    with connected(port, g) as client:
        _params(client, ["/controller.feedback", "/controller.feedback_timeout",
                         "/plant.command_timeout", "/estimator_kalman.estimator"])
        assert client.params["/controller.feedback"] == "none"
        # The switch is judged against the 200 samples before it: not before 0.3 s.
        ros_client.wait_for(meas, lambda s: len(s) > 300, 30.0, "0.3 s of the run")
        client.subscribe_parameters(["/controller.feedback", "/controller.feedback_timeout"])
        client.set_parameters({"/controller.feedback": "kalman"}, rid="swap")
        client.until(lambda: any(n == "/controller.feedback" and v == "kalman" and i == "swap"
                                 for _, n, v, i in client.param_log), 20, "the set's answer")
        assert not client.errors()
        assert ros_client.set_parameters("/controller", {"feedback_timeout": 7.5}) == \
            [(True, "")]
        done = time.monotonic()
        client.until(lambda: client.params.get("/controller.feedback_timeout") == 7.5, 5,
                     "the change made elsewhere")
        seen = next(w for w, n, v, _ in client.param_log
                    if n == "/controller.feedback_timeout" and v == 7.5)
        assert seen - done < 0.5, f"the change reached the client {seen - done:.2f} s late"
    assert g.wait(timeout=120) == 0, g.output
    run = read_run(bag)
    cmd = run.topic(topics.COMMAND)
    t, me_ref, frames = cmd.t_ns, cmd["me_ref"], list(cmd.frame_ids)
    assert t[0] == 0 and (np.diff(t) == 1_000_000).all() and len(t) == 5000
    changes = [i for i in range(1, len(frames)) if frames[i] != frames[i - 1]]
    assert [(frames[i - 1], frames[i]) for i in changes] == [("none", "kalman")]
    i = changes[0]
    step = abs(me_ref[i] - me_ref[i - 1])
    before = np.abs(np.diff(me_ref[i - 201:i])).max()
    assert step <= before, (step, before)
    assert [(e["event"], e["from"], e["to"]) for e in read_events(bag)] == [
        ("feedback_switch", "none", "kalman")]


def test_start_service_advertises_the_estimates_and_the_graph_follows(
        launch_graph: Any) -> None:
    """``twomass/estimator/start`` for luenberger (JSON, published schemas) starts it as the
    CLI does: its estimates channel is advertised and the Topic Graph gains its node;
    ``list`` names it, ``stop`` removes it from the graph again."""
    port = free_port()
    g: GraphProcess = launch_graph("--scenario", "step", "--plant", "clean", *KEEP_PACE,
                                   "--keep-running", "--view", "--view-port", str(port))
    est = topics.estimate_topic("luenberger")
    with connected(port, g) as client:
        client.until(lambda: len(client.services) >= 5, 30, "the services")
        assert {"twomass/estimator/list", "twomass/estimator/start", "twomass/estimator/stop",
                "twomass/estimator/reload", "twomass/use"} <= set(client.services)
        start = client.services["twomass/estimator/start"]
        assert start["request"]["encoding"] == "json"
        assert start["request"]["schemaEncoding"] == "jsonschema"
        assert json.loads(start["request"]["schema"])["required"] == ["name"]
        client.send({"op": "subscribeConnectionGraph"})
        client.until(lambda: "/controller" in client.graph["published"].get(
            topics.COMMAND, []), 30, "the connection graph")
        res = client.call("twomass/estimator/start", {"name": "luenberger"}, timeout=120)
        assert isinstance(res, dict) and res["ok"], res
        assert res["message"].startswith("started luenberger (node /estimator_luenberger")
        client.until(lambda: est in client.channels, 20, f"{est} advertised")
        client.until(lambda: client.graph["published"].get(est) == ["/estimator_luenberger"],
                     20, "the estimator in the graph")
        listed = client.call("twomass/estimator/list", {})
        assert isinstance(listed, dict) and listed["ok"]
        assert [r["state"] for r in listed["estimators"] if r["name"] == "luenberger"] == \
            ["active"]
        res = client.call("twomass/estimator/stop", {"name": "luenberger"}, timeout=120)
        assert isinstance(res, dict) and res["ok"], res
        client.until(lambda: est not in client.graph["published"], 30,
                     "the estimator gone from the graph")
    assert g.stop() == 0, g.output


def _bag_of(tmp_path: Path, seconds: float) -> Path:
    bag = tmp_path / "played.bag"
    run_cli("simulate", "--scenario", str(_scenario(tmp_path, seconds)), "--plant", "clean",
            "--out", str(bag), env=dict(os.environ), check=True, timeout=120)
    return bag


def test_timeline_seeks_a_played_bag(ros_domain: int, tmp_path: Path) -> None:
    """``twomass bag play --view --paused``: a seek to t = 2 s at twice the speed from the
    timeline plays from there on, each message the bag's bytes with its log time; the
    server's time follows; a pause is answered as paused."""
    bag, port = _bag_of(tmp_path, 3.0), free_port()
    reader = open_reader(bag)
    try:
        start = int(reader.start_time)
        want = {int(t): bytes(raw) for c, t, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == topics.STATE])}
    finally:
        reader.close()
    proc = subprocess.Popen([str(BIN / "twomass"), "bag", "play", str(bag), "--paused",
                             "--view", "--view-port", str(port)], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with connected(port, proc) as client:
            client.until(lambda: bool(client.info), 20, "server info")
            assert {"playbackControl", "time"} <= set(client.info["capabilities"])
            client.until(lambda: topics.STATE in client.channels, 60, "the state channel")
            client.subscribe([topics.STATE])
            client.read_for(1.0)
            seek = start + 2_000_000_000
            client.playback_request(0, 2.0, seek, "seek")
            client.until(lambda: any(p["request_id"] == "seek" for p in client.playback), 20,
                         "the answer to the seek")
            answer = next(p for p in client.playback if p["request_id"] == "seek")
            assert answer["did_seek"] and answer["t"] == seek and answer["speed"] == 2.0
            # The player took the speed: its own state says so.
            client.until(lambda: any(p["request_id"] is None and p["speed"] == 2.0
                                     for p in client.playback), 10, "the player at 2x")
            last = max(want)
            client.until(lambda: any(t == last for t, _ in client.frames[topics.STATE]), 30,
                         "the bag's end")
            client.playback_request(1, 1.0, None, "pause")
            client.until(lambda: any(p["request_id"] == "pause" for p in client.playback), 20,
                         "the answer to the pause")
            assert next(p for p in client.playback if p["request_id"] == "pause")["status"] \
                == PAUSED
            assert client.times and max(client.times) >= seek
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"{out}\n{err}"
    got = client.frames[topics.STATE]
    assert got and got[0][0] == seek, f"first message at {got[0][0] if got else None}"
    assert all(t >= seek for t, _ in got)
    assert len(got) >= 0.9 * sum(1 for t in want if t >= seek)  # best effort may drop a few
    for t, payload in got:
        assert payload == want[t], f"bytes at {t} differ from the bag's"


def test_bad_input_gets_a_status_and_the_viewer_and_the_run_go_on(
        launch_graph: Any) -> None:
    """An unknown parameter, a wrong type, a value the node refuses, malformed JSON, an
    unknown service, a garbage frame, a flood: each gets a status (or a failed answer)
    naming why; the values stay, the viewer answers on and the run goes on."""
    port = free_port()
    g: GraphProcess = launch_graph("--scenario", "step", "--plant", "clean", *KEEP_PACE,
                                   "--keep-running", "--view", "--view-port", str(port))
    with connected(port, g) as client:
        _params(client, ["/controller.w0", "/controller.feedback"])
        w0 = client.params["/controller.w0"]

        def status(words: str) -> None:
            client.until(lambda: any(words in m for m in client.errors()), 20,
                         f"a status with {words!r}")

        client.set_parameters({"/controller.nosuch": 1.0})
        status("set /controller.nosuch refused: unknown parameter")
        client.set_parameters({"/controller.w0": "fast"}, rid="type")
        status("/controller refused w0 = fast")
        client.until(lambda: any(i == "type" for *_, i in client.param_log), 10, "an answer")
        assert client.params["/controller.w0"] == w0
        client.set_parameters({"/controller.feedback": "nn_nosuch"})
        status("no node publishes /twomass/estimate/nn_nosuch")
        client.until(lambda: "twomass/use" in client.services, 10, "the services")
        res = client.call("twomass/use", b"{not json")
        assert isinstance(res, dict) and not res["ok"] and "not JSON" in res["message"]
        res = client.call("twomass/estimator/start", {"name": 3})
        assert isinstance(res, dict) and not res["ok"] and "name must be a string" in \
            res["message"]
        assert client.call("twomass/nosuch", {}, service_id=99999) == "Unknown service"
        client.advertise(topics.REFERENCE, "json", "")
        status("does not support clientPublish")  # off without --allow-publish
        client.send("this is not a protocol message")
        client.send(b"\x07garbage")
        for k in range(300):
            client.get_parameters(["/controller.w0"], rid=f"flood{k}")
            client.set_parameters({f"/controller.nosuch{k}": k})
        client.read_for(2.0)
        client.get_parameters(["/controller.feedback"], rid="after")
        client.until(lambda: any(i == "after" for *_, i in client.param_log), 20,
                     "an answer after the flood")
        assert client.params["/controller.feedback"] == "true"
        assert client.params["/controller.w0"] == w0
    assert g.proc.poll() is None, "the run ended"
    assert g.stop() == 0, g.output


def test_client_setpoint_in_a_realtime_run(launch_graph: Any, ros_client: RosClient) -> None:
    """``--allow-publish``: a client's {"w_ref": 0.42} goes out on /twomass/reference and
    holds (the reference node leaves its scenario); a setpoint out of bounds is refused
    with a status, and the run goes on."""
    g: GraphProcess = launch_graph("--scenario", "step", "--plant", "clean", "--mode",
                                   "realtime", "--keep-running")
    port = free_port()
    proc = _view(["--port", str(port), "--allow-publish"])
    ref = ros_client.record(topics.REFERENCE, topics.REFERENCE_NAMES)
    try:
        with connected(port, proc) as client:
            client.until(lambda: bool(client.info), 20, "server info")
            assert "clientPublish" in client.info["capabilities"]
            _params(client, ["/reference.follow_scenario"])
            client.subscribe_parameters(["/reference.follow_scenario"])
            channel = client.advertise(topics.REFERENCE, "json", "")
            # Until the viewer has the run's run_info (latched, it may come after the
            # client connected) it refuses every setpoint as "the run is not known yet".
            end = time.monotonic() + 20
            while True:
                client.publish(channel, b'{"w_ref": 9.0}')
                try:
                    client.until(lambda: any("w_ref 9: expected a finite speed" in m
                                             for m in client.errors()), 1, "the refusal")
                    break
                except AssertionError:
                    if time.monotonic() > end:
                        raise
            client.publish(channel, b'{"w_ref": 0.42}')
            client.until(lambda: client.params.get("/reference.follow_scenario") is False,
                         10, "follow_scenario false")
            client.publish(channel, b'{"w_ref": 0.42}')
            ros_client.wait_for(ref, lambda s: len(s) > 0 and s["w_ref"][-1] == 0.42, 20,
                                "the setpoint on /twomass/reference")
            n = len(ref)
            for _ in range(10):  # the scenario's w_ref would come 1000 times a second
                client.publish(channel, b'{"w_ref": 0.42}')
                client.read_for(0.05)
                ros_client.spin(0.05)
            assert len(ref) > n and all(v == 0.42 for v in ref["w_ref"][n:])
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"{out}\n{err}"
    assert g.proc.poll() is None, "the run ended"


def _network_address() -> str | None:
    """An address of this machine other than loopback, or None."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))  # no packet is sent: this only picks a route
            addr = str(s.getsockname()[0])
        except OSError:
            return None
    return None if addr.startswith("127.") else addr


def test_tls_viewer_serves_wss(ros_domain: int, tmp_path: Path) -> None:
    """--tls-cert/--tls-key: the viewer speaks wss:// with that certificate (and says so)."""
    import ssl

    from websockets.sync.client import connect

    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    made = subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes",
                           "-keyout", str(key), "-out", str(cert), "-days", "1", "-subj",
                           "/CN=127.0.0.1"], capture_output=True, text=True, check=False)
    if made.returncode != 0:
        pytest.skip(f"openssl cannot make a certificate: {made.stderr.strip()}")
    port = free_port()
    proc = _view(["--port", str(port), "--tls-cert", str(cert), "--tls-key", str(key)])
    ctx = ssl.create_default_context(cafile=str(cert))
    ctx.check_hostname = False
    try:
        end = time.monotonic() + 60
        while True:
            try:
                ws = connect(f"wss://127.0.0.1:{port}", ssl=ctx, open_timeout=5,
                             subprotocols=["foxglove.sdk.v1"])  # type: ignore[list-item]
                break
            except (OSError, TimeoutError):
                assert proc.poll() is None and time.monotonic() < end, "no wss server"
                time.sleep(0.2)
        with ws:
            info = json.loads(ws.recv(timeout=10))
            assert info["op"] == "serverInfo"
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"{out}\n{err}"
    assert f"wss://127.0.0.1:{port}" in out


def _view(args: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen([str(BIN / "twomass"), "view", *args], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_network_address_is_read_only_without_allow_control(ros_domain: int) -> None:
    """``--host`` a network address without --allow-control: the viewer says read-only on
    stderr and to the client, refuses sets, services and publishing, and lists on."""
    host = _network_address()
    if host is None:
        pytest.skip("this machine has no address but loopback")
    port = free_port()
    proc = _view(["--host", host, "--port", str(port), "--allow-publish"])
    try:
        with connected(port, proc, host=host) as client:
            client.until(lambda: bool(client.info), 20, "server info")
            assert "clientPublish" not in client.info["capabilities"]
            client.get_parameters([])
            client.until(lambda: any("read-only viewer" in m for _, m in client.statuses),
                         20, "the read-only notice")
            client.set_parameters({"/controller.feedback": "kalman"})
            client.until(lambda: any("set /controller.feedback refused: read-only" in m
                                     for m in client.errors()), 20, "the refusal")
            client.until(lambda: "twomass/use" in client.services, 10, "the services")
            res = client.call("twomass/use", {"name": "kalman"})
            assert isinstance(res, dict) and not res["ok"] and "read-only" in res["message"]
            listed = client.call("twomass/estimator/list", {}, timeout=60)
            assert isinstance(listed, dict) and "read-only" not in listed["message"]
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"{out}\n{err}"
    assert "read-only viewer" in err


def test_token_unlocks_control_per_client(ros_domain: int) -> None:
    """With --token, a client may change nothing until it sets twomass.token to it; the
    token is never sent back."""
    port = free_port()
    proc = _view(["--port", str(port), "--token", "s3cret"])
    try:
        with connected(port, proc) as client:
            client.until(lambda: "twomass/use" in client.services, 20, "the services")
            # A verb that changes nothing on any graph (the machine may be shared).
            stop = {"name": "nosuch_estimator"}
            res = client.call("twomass/estimator/stop", stop)
            assert isinstance(res, dict) and "give the token first" in res["message"]
            client.set_parameters({"twomass.token": "wrong"}, rid="t1")
            client.until(lambda: "wrong token" in client.errors(), 10, "wrong token")
            client.set_parameters({"twomass.token": "s3cret"}, rid="t2")
            client.until(lambda: any("token accepted" in m for _, m in client.statuses), 10,
                         "token accepted")
            assert "twomass.token" not in client.params
            res = client.call("twomass/estimator/stop", stop, timeout=60)
            # Refused for what the CLI refuses it for, no longer for the token.
            assert isinstance(res, dict) and not res["ok"] and "token" not in res["message"]
            assert "nosuch_estimator" in res["message"] or "no controller" in res["message"]
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"{out}\n{err}"
    assert "s3cret" not in out + err


def test_shipped_layout_switches_the_feedback_with_one_click() -> None:
    """docs/foxglove-layout.json: buttons that call twomass/use for an estimator each, a
    start panel, the Parameters and Topic Graph panels; all in the layout's tree."""
    from tests.conftest import REPO

    layout = json.loads((REPO / "docs" / "foxglove-layout.json").read_text())
    cfg = layout["configById"]
    uses = {json.loads(c["requestPayload"])["name"] for pid, c in cfg.items()
            if pid.startswith("CallService!") and c["serviceName"] == "twomass/use"}
    assert {"nn_ff_opt", "kalman", "true"} <= uses
    assert cfg["CallService!start"]["serviceName"] == "twomass/estimator/start"
    assert {"Parameters!run", "TopicGraph!run"} <= set(cfg)
