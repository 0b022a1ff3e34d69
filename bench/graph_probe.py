"""A probe process for bench_graph.py: arrival time of every sample on each topic.

``python bench/graph_probe.py OUT.npz TOPIC...`` subscribes raw to the topics and keeps,
per message, the header stamp and the system-wide monotonic arrival time; SIGINT
writes ``OUT.npz`` (arrays ``<topic>.stamp`` and ``<topic>.arrival``, in ns).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from twomass_nodes.executor import make_executor
from twomass_nodes.qos import SAMPLE_QOS
from twomass_nodes.wire import stamp_ns


def main() -> None:
    """Record arrivals until SIGINT, then write them."""
    out, names = sys.argv[1], sys.argv[2:]
    rclpy.init(args=[])
    node = rclpy.create_node("graph_probe")
    got: dict[str, list[tuple[int, int]]] = {t: [] for t in names}
    clock = time.monotonic_ns
    for topic in names:
        rows = got[topic]
        node.create_subscription(Clock if topic == "/clock" else JointState, topic,
                                 lambda raw, rows=rows: rows.append((stamp_ns(raw), clock())),
                                 SAMPLE_QOS, raw=True)
    ex = make_executor()
    ex.add_node(node)
    print("probe ready", flush=True)
    try:
        while True:
            ex.spin_once(timeout_sec=0.1)
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
    arrays = {}
    for topic, rows in got.items():
        a = np.array(rows, dtype=np.int64).reshape(-1, 2)
        arrays[f"{topic}.stamp"] = a[:, 0]
        arrays[f"{topic}.arrival"] = a[:, 1]
    np.savez(out, **arrays)
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
