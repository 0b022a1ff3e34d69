"""An estimator started into a running lockstep graph: time to its first estimate, and
how much the loop slows down while it joins.

``python bench/bench_estimator_start.py [--estimator kalman] [--repeats 3]`` launches
the default graph on ``closed_loop`` (lockstep, as fast as it goes, kept running),
measures the sample rate of /twomass/measurement over 3 s, runs ``twomass estimator
start NAME``, and measures the rate again from the start command until 2 s after its
first estimate. Prints the time to the first estimate and the slow-down in %.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

BIN = Path(sys.executable).parent
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def _rate(node: rclpy.node.Node, ex: object, seconds: float, stamps: list[int]) -> float:
    """Samples per wall-clock second over ``seconds``."""
    n0, t0 = len(stamps), time.monotonic()
    while time.monotonic() - t0 < seconds:
        ex.spin_once(timeout_sec=0.05)  # type: ignore[attr-defined]
    return (len(stamps) - n0) / (time.monotonic() - t0)


def one(name: str, domain: int) -> tuple[float, float, float]:
    """(s to the first estimate, rate before, rate while joining) of one trial."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    os.environ.update(env)
    graph = subprocess.Popen([str(BIN / "twomass"), "launch", "--scenario", "closed_loop",
                              "--feedback", "true", "--keep-running"], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert graph.stdout is not None
    for line in graph.stdout:
        if " connected (" in line:
            break
    rclpy.init(args=[])
    node = rclpy.create_node("bench_estimator_start")
    from twomass_nodes.executor import make_executor

    ex = make_executor()
    ex.add_node(node)
    stamps: list[int] = []
    node.create_subscription(JointState, "/twomass/measurement",
                             lambda m: stamps.append(m.header.stamp.sec), QOS)
    try:
        before = _rate(node, ex, 3.0, stamps)
        n0, t0 = len(stamps), time.monotonic()
        start = subprocess.Popen([str(BIN / "twomass"), "estimator", "start", name], env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        while start.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        out = start.stdout.read() if start.stdout else ""
        m = re.search(r"([\d.]+) s after start", out)
        first = float(m.group(1)) if m else float("nan")
        _rate(node, ex, 2.0, stamps)
        during = (len(stamps) - n0) / (time.monotonic() - t0)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        graph.send_signal(2)
        graph.wait(timeout=60)
        subprocess.run(["pkill", "-f", f"__node:=estimator_{name}"], check=False)
    return first, before, during


def main() -> None:
    """Print the figures of each trial and the median."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--estimator", default="kalman")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rows = []
    for i in range(args.repeats):
        first, before, during = one(args.estimator, 140 + i)
        slow = 100.0 * (1.0 - during / before) if before > 0 else float("nan")
        rows.append((first, slow))
        print(f"trial {i + 1}: first estimate {first:.2f} s after start; loop "
              f"{before:.0f} samples/s before, {during:.0f} while joining ({slow:+.1f} % "
              "slower)", flush=True)
    firsts = sorted(r[0] for r in rows)
    slows = sorted(r[1] for r in rows)
    print(f"median: first estimate {firsts[len(firsts) // 2]:.2f} s, slow-down "
          f"{slows[len(slows) // 2]:+.1f} % (load {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
