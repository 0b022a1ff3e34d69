"""The Foxglove viewer and a real WebSocket client: schemas, raw CDR, equal to the bag."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import BIN, next_domain_id, run_cli
from twomass_bags.bagio import open_reader
from twomass_bags.msgdefs import MSGDEFS
from twomass_common import topics

pytest.importorskip("websockets")
from tests.integration.wsclient import connected, free_port

JOINT_STATE = "sensor_msgs/msg/JointState"
# Paced at wall-clock speed so that the run outlasts a client that joins late.
RUN = """\
name: view_run
duration: 2.0
w_ref: {interp: step, points: [[0.0, 0.0], [0.05, 0.3]]}
mL: {interp: step, points: [[0.0, 0.0], [1.0, 0.2]]}
"""


@pytest.fixture
def view_env() -> Iterator[dict[str, str]]:
    """Loopback discovery and a domain of this test's own (one set by the caller is kept)."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(next_domain_id()))
    yield env


def _typestore_from(channel: dict[str, Any]) -> Any:
    """A typestore that knows the channel's type from its advertised schema alone."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    return store


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _same(a: Any, b: Any) -> bool:
    """Two decoded JointStates are equal field by field (the values bit for bit)."""
    return (_stamp(a) == _stamp(b) and a.header.frame_id == b.header.frame_id
            and list(a.name) == list(b.name) and a.position.tobytes() == b.position.tobytes()
            and a.velocity.tobytes() == b.velocity.tobytes()
            and a.effort.tobytes() == b.effort.tobytes())


def test_launch_view_forwards_the_bags_messages(view_env: dict[str, str],
                                                tmp_path: Path) -> None:
    """A client of ``twomass launch --view`` gets /twomass/state and /twomass/command with
    their full ros2msg schemas; every message it receives, decoded from the advertised
    schema alone, equals the bag's message with the same stamp, byte for byte."""
    scenario, bag, port = tmp_path / "run.yaml", tmp_path / "run.bag", free_port()
    scenario.write_text(RUN)
    proc = subprocess.Popen(
        [str(BIN / "twomass"), "launch", "--scenario", str(scenario), "--plant", "rig",
         "--feedback", "true", "--rate", "1", "--record", str(bag), "--view",
         "--view-port", str(port)], env=view_env, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    wanted = [topics.STATE, topics.COMMAND]
    try:
        with connected(port, proc) as client:
            client.until(lambda: all(n in client.channels for n in wanted), 120,
                         f"advertised {wanted}")
            client.subscribe(wanted)
            client.read_until_closed(timeout=240)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, f"{out}\n{err}"

    for name in wanted:
        ch = client.channels[name]
        assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == \
            ("cdr", "ros2msg", JOINT_STATE)
        assert ch["schema"] == MSGDEFS[JOINT_STATE][0]

    reader = open_reader(bag)
    try:
        in_bag: dict[str, dict[int, bytes]] = {n: {} for n in wanted}
        stores = {n: _typestore_from(client.channels[n]) for n in wanted}  # one each: slow
        for conn, _t, raw in reader.messages(
                connections=[c for c in reader.connections if c.topic in wanted]):
            in_bag[conn.topic][_stamp(stores[conn.topic]
                                      .deserialize_cdr(bytes(raw), JOINT_STATE))] = bytes(raw)
    finally:
        reader.close()
    for name in wanted:
        store = _typestore_from(client.channels[name])
        got = client.frames[name]
        # Best effort may drop some on a busy machine, but a run of 2 s shows plenty.
        assert len(got) >= 100, f"{name}: only {len(got)} messages reached the client"
        for log_time, payload in got:
            msg = store.deserialize_cdr(payload, JOINT_STATE)
            t = _stamp(msg)
            assert log_time == t, f"{name}: log time {log_time} for the sample stamped {t}"
            assert t in in_bag[name], f"{name}: stamp {t} is not in the bag"
            assert payload == in_bag[name][t], f"{name} at {t}: bytes differ from the bag's"
            assert _same(msg, store.deserialize_cdr(in_bag[name][t], JOINT_STATE))
        stamps = [t for t, _p in got]
        assert stamps == sorted(set(stamps)), f"{name}: repeated or out-of-order samples"
    # The feedback source in use travels in the command's frame_id.
    store = _typestore_from(client.channels[topics.COMMAND])
    assert {store.deserialize_cdr(p, JOINT_STATE).header.frame_id
            for _t, p in client.frames[topics.COMMAND]} == {"true"}


class _LatePublisher:
    """A test node that starts publishing a new estimate topic once asked to."""

    def __init__(self, topic: str) -> None:
        """Create the node (no publisher yet) and spin it in a thread."""
        import rclpy

        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context)
        self.node = rclpy.create_node("view_test_publisher", context=self.context)
        self.topic = topic
        self.sent: list[tuple[int, list[float]]] = []  # (stamp, position) published
        self._go = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def start(self) -> None:
        """Create the publisher now and publish every 10 ms."""
        self._go.set()

    def _run(self) -> None:
        from sensor_msgs.msg import JointState

        from twomass_nodes.qos import SAMPLE_QOS

        self._go.wait()
        if self._stop.is_set():
            return
        pub = self.node.create_publisher(JointState, self.topic, SAMPLE_QOS)
        k = 0
        while not self._stop.is_set():
            k += 1
            msg = JointState()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 10_000_000,
                                                                    1_000_000_000)
            msg.name, msg.position = ["w2", "ms"], [0.001 * k, -0.002 * k]
            self.sent.append((k * 10_000_000, [0.001 * k, -0.002 * k]))
            pub.publish(msg)
            time.sleep(0.01)

    def close(self) -> None:
        """Stop publishing and shut the node down."""
        self._stop.set()
        self._go.set()
        self._thread.join(timeout=5)
        self.node.destroy_node()
        self.context.try_shutdown()


def test_view_advertises_a_topic_that_appears_later(view_env: dict[str, str],
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """``twomass view`` runs before the topic exists; once a publisher appears the
    topic is advertised, and a client that subscribes gets the published bytes."""
    for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID"):
        monkeypatch.setenv(k, view_env[k])  # the test's publisher on the viewer's domain
    late = topics.estimate_topic("late_observer")
    port = free_port()
    proc = subprocess.Popen([str(BIN / "twomass"), "view", "--port", str(port)],
                            env=view_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    pub = _LatePublisher(late)
    try:
        with connected(port, proc) as client:
            client.read_for(1.0)
            assert late not in client.channels
            pub.start()
            client.until(lambda: late in client.channels, 60, f"advertised {late}")
            client.subscribe([late])
            end = time.monotonic() + 60
            while len(client.frames[late]) < 20 and time.monotonic() < end:
                client.read_for(0.5)
    finally:
        pub.close()
        proc.terminate()
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, f"{out}\n{err}"
    assert f"advertising {late} ({JOINT_STATE})" in out
    got = client.frames[late]
    assert len(got) >= 20, f"only {len(got)} messages of {late}"
    store = _typestore_from(client.channels[late])
    sent = dict(pub.sent)
    for log_time, payload in got:
        msg = store.deserialize_cdr(payload, JOINT_STATE)
        assert log_time == _stamp(msg)
        assert list(msg.name) == ["w2", "ms"] and msg.position.tolist() == sent[log_time]


@pytest.mark.parametrize("args, expected", [
    (["view", "--port", "70000"], "--port 70000: expected a TCP port from 0 to 65535"),
    (["view", "--host", ""], "expected an address to listen on"),
    (["launch", "--scenario", "closed_loop", "--view", "--view-port", "-1"],
     "--view-port -1: expected a TCP port"),
    (["view", "--tls-cert", "nope.pem", "--tls-key", "nope.pem"],
     "--tls-cert nope.pem: no such file (expected a PEM file)"),
    (["view", "--tls-cert", "nope.pem"], "--tls-cert and --tls-key go together"),
    (["view", "--token", ""], "--token '': expected a secret string"),
])
def test_bad_view_options_are_one_line(args: list[str], expected: str,
                                       view_env: dict[str, str]) -> None:
    """A port out of range or an empty host: one line naming it, exit code 2."""
    res = run_cli(*args, env=view_env, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert expected in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr


def test_view_port_in_use_is_one_line(view_env: dict[str, str]) -> None:
    """A port something already listens on: one line naming it and exit code 2."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        res = run_cli("view", "--port", str(port), env=view_env, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert f"--port {port}: cannot listen on 127.0.0.1:{port}" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def _leaves(node: Any) -> list[str]:
    """Panel ids of a layout's split tree."""
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_shipped_layout_names_the_contracts_signals() -> None:
    """docs/foxglove-layout.json: every panel of the tree is configured, and every plotted
    path reads the signal its label names at its index in the topic contract."""
    from tests.conftest import REPO

    layout = json.loads((REPO / "docs" / "foxglove-layout.json").read_text())
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes"}
    assert sorted(_leaves(layout["layout"])) == sorted(layout["configById"])
    names = {topics.REFERENCE: topics.REFERENCE_NAMES, topics.STATE: topics.STATE_NAMES,
             topics.COMMAND: topics.COMMAND_NAMES}
    plotted = []
    for pid, cfg in layout["configById"].items():
        if not pid.startswith("Plot!"):
            continue
        for p in cfg["paths"]:
            topic, field = p["value"].split(".", 1)
            assert field.startswith("position[") and field.endswith("]"), p["value"]
            i = int(field[len("position["):-1])
            signal = p["label"].split()[0]
            known = names.get(topic) or (topics.ESTIMATE_NAMES
                                         if topics.estimator_of(topic) else ())
            assert i < len(known) and known[i] == signal, f"{p['value']} is not {signal}"
            plotted.append(signal)
    assert {"w_ref", "w1", "w2", "ms", "me_ref"} <= set(plotted)
    feedback = layout["configById"]["StateTransitions!feedback"]["paths"][0]["value"]
    assert feedback == f"{topics.COMMAND}.header.frame_id"
