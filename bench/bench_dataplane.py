"""What a compiled sample path under an rclpy node buys: a JointState ping-pong.

Two processes, each an rclpy node; a sample goes A -> B -> A, 10000 round trips after
500 of warm-up, one-way = round trip / 2. Two ways of carrying it:

- ``rclpy``: as the sample nodes do today, a raw subscription callback on the nodes'
  executor (``twomass_nodes.executor.make_executor``) and a raw publish of the CDR
  bytes the nodes' codec makes;
- ``compiled``: ``twomass_nodes.dataplane``, a CPython extension that waits, takes and
  publishes through rcl on the same rclpy node, with the GIL released while it waits.

Both use the topic contract's sample QoS (reliable, keep last 1000, transient local).
Prints one line per way: median and p99 one-way latency in microseconds.

    .venv/bin/python bench/bench_dataplane.py [--trips N]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np

WARMUP = 500
PING, PONG = "/bench/ping", "/bench/pong"
NAMES = ("w1", "me", "x")


def _node(name: str) -> Any:
    """An rclpy node of its own context (one per process)."""
    import rclpy

    rclpy.init(args=[])
    return rclpy.create_node(name)


def pong(way: str, trips: int) -> None:
    """Echo every ping back as a pong (the far end)."""
    node = _node("bench_pong")
    n = trips + WARMUP
    if way == "compiled":
        from twomass_nodes import dataplane as dp

        rd, wr = dp.Reader(node, PING), dp.Writer(node, PONG, NAMES)
        done = 0
        while done < n:
            if rd.wait(5.0):
                got = rd.take()
                while got is not None:
                    wr.publish(got[0], got[1])
                    done += 1
                    got = rd.take()
        time.sleep(1.0)  # let the last pong be acknowledged
        rd.close()
        wr.close()
        return
    from sensor_msgs.msg import JointState

    from twomass_nodes.executor import make_executor
    from twomass_nodes.qos import SAMPLE_QOS

    pub = node.create_publisher(JointState, PONG, SAMPLE_QOS)
    count = [0]

    def on_ping(raw: bytes) -> None:
        pub.publish(raw)  # type: ignore[arg-type]  (rclpy publishes bytes as they are)
        count[0] += 1

    node.create_subscription(JointState, PING, on_ping, SAMPLE_QOS, raw=True)
    ex = make_executor()
    ex.add_node(node)
    while count[0] < n:
        ex.spin_once(timeout_sec=5.0)
    time.sleep(1.0)


def ping(way: str, trips: int) -> np.ndarray:
    """Round-trip times [s] of ``trips`` samples after the warm-up."""
    far = subprocess.Popen([sys.executable, __file__, "--pong", way, str(trips)])
    node = _node("bench_ping")
    rtt = []
    try:
        if way == "compiled":
            from twomass_nodes import dataplane as dp

            rd, wr = dp.Reader(node, PONG), dp.Writer(node, PING, NAMES)
            while node.count_subscribers(PING) < 1 or node.count_publishers(PONG) < 1:
                time.sleep(0.05)
            time.sleep(0.5)
            for k in range(trips + WARMUP):
                t0 = time.perf_counter()
                wr.publish(k, (0.1, 0.2, 0.3))
                while True:
                    if not rd.wait(5.0):
                        raise RuntimeError(f"no pong {k} within 5 s")
                    got = rd.take()
                    if got is not None:
                        break
                if k >= WARMUP:
                    rtt.append(time.perf_counter() - t0)
            rd.close()
            wr.close()
        else:
            from sensor_msgs.msg import JointState

            from twomass_bags.codec import JointStateCodec
            from twomass_nodes.executor import make_executor
            from twomass_nodes.qos import SAMPLE_QOS

            codec = JointStateCodec(NAMES)
            pub = node.create_publisher(JointState, PING, SAMPLE_QOS)
            got: list[bytes] = []
            node.create_subscription(JointState, PONG, got.append, SAMPLE_QOS, raw=True)
            ex = make_executor()
            ex.add_node(node)
            while node.count_subscribers(PING) < 1 or node.count_publishers(PONG) < 1:
                ex.spin_once(timeout_sec=0.05)
            time.sleep(0.5)
            for k in range(trips + WARMUP):
                t0 = time.perf_counter()
                got.clear()
                pub.publish(codec.encode_one(k, (0.1, 0.2, 0.3)))  # type: ignore[arg-type]
                while not got:
                    ex.spin_once(timeout_sec=5.0)
                if k >= WARMUP:
                    rtt.append(time.perf_counter() - t0)
    finally:
        far.wait(60)
    return np.array(rtt)


def main() -> None:
    """Both ways, each measured in a process of its own (one rclpy context each)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trips", type=int, default=10000)
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(180 + os.getpid() % 40))
    from twomass_nodes import dataplane

    for way in ("rclpy", "compiled") if dataplane.AVAILABLE else ("rclpy",):
        out = subprocess.run([sys.executable, __file__, "--ping", way, str(args.trips)],
                             capture_output=True, text=True, check=False)
        print(out.stdout.strip() or out.stderr.strip()[-600:], flush=True)
    if not dataplane.AVAILABLE:
        print("compiled: twomass_nodes._dataplane is not built here (no ROS headers)")


def _report(way: str, trips: int) -> None:
    """Measure one way and print its line."""
    one_way = ping(way, trips) / 2 * 1e6
    print(f"{way:9s} one-way median {np.median(one_way):6.1f} us, p99 "
          f"{np.percentile(one_way, 99):6.1f} us, max {one_way.max():8.1f} us "
          f"({trips} round trips)")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] in ("--ping", "--pong"):
        (_report if sys.argv[1] == "--ping" else pong)(sys.argv[2], int(sys.argv[3]))
    else:
        main()
