"""The compiled sample path: JointState through rcl, beside rclpy endpoints on one topic.

Two rclpy contexts in this process are two DDS participants; a compiled writer on one
and rclpy's subscription on the other (and the other way round) must see the same
samples, in order, as rclpy's own endpoints would.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from twomass_nodes import dataplane
from twomass_nodes.qos import SAMPLE_QOS

pytestmark = pytest.mark.skipif(not dataplane.AVAILABLE, reason="built without ROS headers")
NAMES = ("w1", "me")


@pytest.fixture
def two_nodes(ros_domain: int) -> Iterator[tuple[Any, Any]]:
    """Two rclpy nodes, each of its own context (participant), on the test's domain."""
    made = []
    for name in ("a", "b"):
        ctx = Context()
        rclpy.init(args=[], context=ctx, domain_id=ros_domain)
        made.append((ctx, rclpy.create_node(f"dataplane_{name}", context=ctx)))
    yield made[0][1], made[1][1]
    for ctx, node in made:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _matched(pub_node: Any, topic: str, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while pub_node.count_subscribers(topic) < 1:
        assert time.monotonic() < end, f"no subscriber of {topic}"
        time.sleep(0.02)
    time.sleep(0.2)  # the match on the other side as well


def test_compiled_writer_to_compiled_reader_keeps_stamps_and_values(two_nodes: Any) -> None:
    """50 samples, in order, to the bit; then nothing more to take."""
    a, b = two_nodes
    wr = dataplane.Writer(a, "/dp/test", NAMES)
    rd = dataplane.Reader(b, "/dp/test")
    try:
        _matched(a, "/dp/test")
        for k in range(50):
            wr.publish(k * 1_000_000, (0.5 * k, -1e-3 * k))
        got = []
        end = time.monotonic() + 10.0
        while len(got) < 50 and time.monotonic() < end:
            if rd.wait(0.5):
                while (m := rd.take()) is not None:
                    got.append(m)
        assert got == [(k * 1_000_000, (0.5 * k, -1e-3 * k)) for k in range(50)]
        assert rd.take() is None
    finally:
        rd.close(), wr.close()


def test_compiled_endpoints_match_rclpy_ones(two_nodes: Any) -> None:
    """rclpy publisher -> compiled reader; compiled writer -> rclpy subscription (names
    and stamp as rclpy writes them)."""
    a, b = two_nodes
    pub = a.create_publisher(JointState, "/dp/in", SAMPLE_QOS)
    rd = dataplane.Reader(b, "/dp/in")
    wr = dataplane.Writer(b, "/dp/out", NAMES)
    seen: list[JointState] = []
    a.create_subscription(JointState, "/dp/out", seen.append, SAMPLE_QOS)
    try:
        _matched(a, "/dp/in")
        msg = JointState(name=list(NAMES), position=[1.0, 2.0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 4
        pub.publish(msg)
        assert rd.wait(5.0)
        assert rd.take() == (3_000_000_004, (1.0, 2.0))
        _matched(b, "/dp/out")
        wr.publish(5_000_000_006, [7.0, 8.0])
        ex = SingleThreadedExecutor(context=a.context)
        ex.add_node(a)
        end = time.monotonic() + 5.0
        while not seen and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        ex.remove_node(a)
        assert seen and list(seen[0].name) == list(NAMES)
        assert (seen[0].header.stamp.sec, seen[0].header.stamp.nanosec) == (5, 6)
        assert list(seen[0].position) == [7.0, 8.0]
    finally:
        rd.close(), wr.close()


def test_bad_values_are_refused_and_closed_endpoints_say_so(two_nodes: Any) -> None:
    """A wrong count or type is an error naming it; a closed endpoint refuses its use."""
    a, _ = two_nodes
    wr = dataplane.Writer(a, "/dp/bad", NAMES)
    with pytest.raises(ValueError, match="expected 2 values, got 3"):
        wr.publish(0, (1.0, 2.0, 3.0))
    with pytest.raises(TypeError):
        wr.publish(0, ("x", 2.0))
    wr.close()
    with pytest.raises(ValueError, match="closed"):
        wr.publish(0, (1.0, 2.0))
    rd = dataplane.Reader(a, "/dp/bad")
    rd.close()
    with pytest.raises(ValueError, match="closed"):
        rd.take()


def test_taker_hands_over_the_bytes_of_every_topic_as_a_raw_subscription_would(
        two_nodes: Any) -> None:
    """Two topics of two types: every message's CDR, as rclpy's raw subscription takes
    it, with its topic's index and a receive time; nothing twice; closed, it refuses."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    a, b = two_nodes
    js = a.create_publisher(JointState, "/dp/js", SAMPLE_QOS)
    st = a.create_publisher(String, "/dp/str", SAMPLE_QOS)
    raw: list[bytes] = []
    b.create_subscription(JointState, "/dp/js", raw.append, SAMPLE_QOS, raw=True)
    taker = dataplane.Taker(b)
    try:
        assert taker.add("/dp/js", dataplane.type_support(JointState), True, True, 100) == 0
        assert taker.add("/dp/str", dataplane.type_support(String), False, False, 100) == 1
        _matched(a, "/dp/js")
        _matched(a, "/dp/str")
        before = time.time_ns()
        for k in range(5):
            msg = JointState(name=list(NAMES), position=[float(k), -1.0])
            msg.header.stamp.sec = k
            js.publish(msg)
        st.publish(String(data="run record"))
        got: list[tuple[int, bytes, int]] = []
        end = time.monotonic() + 10.0
        while len(got) < 6 and time.monotonic() < end:
            got += taker.take(1000)
            time.sleep(0.02)
        ex = SingleThreadedExecutor(context=b.context)
        ex.add_node(b)
        while len(raw) < 5 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        ex.remove_node(b)
        assert [i for i, _, _ in got] == [0] * 5 + [1]
        assert [m for _, m, _ in got[:5]] == raw
        assert deserialize_message(got[5][1], String).data == "run record"
        assert all(before <= t <= time.time_ns() for _, _, t in got)
        assert taker.take(1000) == []
    finally:
        taker.close()
    with pytest.raises(ValueError, match="closed"):
        taker.take(10)


def test_a_removed_taker_topic_takes_nothing_more_and_the_others_go_on(two_nodes: Any) -> None:
    """remove(index) ends one subscription: its topic is no longer taken, the others
    keep their indices, a new one gets a new index, and a wrong index is named."""
    from std_msgs.msg import String

    a, b = two_nodes
    pubs = {t: a.create_publisher(String, t, SAMPLE_QOS) for t in ("/dp/r0", "/dp/r1")}
    taker = dataplane.Taker(b)
    try:
        ts = dataplane.type_support(String)
        assert [taker.add(t, ts, True, False, 100) for t in pubs] == [0, 1]
        for t in pubs:
            _matched(a, t)
        taker.remove(0)
        with pytest.raises(IndexError, match="no subscription 0"):
            taker.remove(0)
        with pytest.raises(IndexError, match="no subscription 7"):
            taker.remove(7)
        for t, pub in pubs.items():
            pub.publish(String(data=t))
        got: list[tuple[int, bytes, int]] = []
        end = time.monotonic() + 10.0
        while not got and time.monotonic() < end:
            got += taker.take(1000)
            time.sleep(0.02)
        time.sleep(0.2)
        got += taker.take(1000)
        assert [i for i, _, _ in got] == [1]
        assert taker.add("/dp/r0", ts, True, False, 100) == 2
    finally:
        taker.close()


def _watched(body: str) -> subprocess.CompletedProcess[str]:
    code = ("import time\nfrom twomass_nodes import dataplane\n"
            "w = dataplane.Watchdog(0.3, 'stuck: no turn for 0.3 s', 3)\n" + body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=30)


def test_a_watchdog_not_petted_ends_the_process_with_its_line_and_code() -> None:
    """The thread needs no GIL: a main thread that sleeps holding it (as one stuck in a
    library does; ctypes.PyDLL keeps the GIL through the call) is ended all the same."""
    done = _watched("import ctypes\nctypes.PyDLL(None).sleep(5)\nprint('not ended')")
    assert done.returncode == 3, done
    assert done.stderr.strip() == "stuck: no turn for 0.3 s"
    assert "not ended" not in done.stdout


def test_a_petted_watchdog_lets_the_process_go_on_and_closes() -> None:
    done = _watched("for _ in range(20):\n    w.pet()\n    time.sleep(0.05)\n"
                    "w.close()\ntime.sleep(0.5)\nprint('went on')")
    assert done.returncode == 0, done
    assert done.stdout.strip() == "went on"
