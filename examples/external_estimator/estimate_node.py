"""A feedback estimator node that uses nothing of twomass: only the topic contract.

Subscribes /twomass/measurement, publishes /twomass/estimate/<name> with the
measurement's stamp; then ``twomass param set /controller feedback <name>`` feeds it
back. ``estimate`` is a placeholder (w2 = w1, ms = 0: the k1, k2 feedbacks see no
torsion); put a real estimator there. Run it next to a graph::

    twomass launch --scenario closed_loop --mode realtime --keep-running &
    python estimate_node.py --name ext &
    twomass param set /controller feedback ext
"""

from __future__ import annotations

import argparse

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

# The contract's sample QoS (docs/topics.md): the controller subscribes transient local,
# which a volatile publisher would not match.
SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def estimate(w1: float, me: float) -> tuple[float, float]:
    """Placeholder estimator: (w2_hat, ms_hat) [p.u.] from this sample's w1, me."""
    return w1, 0.0


class EstimateNode(Node):
    """One estimate per measurement, stamped with the measurement's stamp."""

    def __init__(self, name: str) -> None:
        """Wire /twomass/measurement to /twomass/estimate/<name>."""
        super().__init__(f"estimator_{name}")
        self.pub = self.create_publisher(JointState, f"/twomass/estimate/{name}", SAMPLE_QOS)
        self.create_subscription(JointState, "/twomass/measurement", self.on_measurement,
                                 SAMPLE_QOS)

    def on_measurement(self, msg: JointState) -> None:
        """Step the estimator on w1, me (looked up by name) and publish [w2, ms]."""
        if not self.context.ok():
            return  # shutting down: the publisher is gone
        values = dict(zip(msg.name, msg.position, strict=True))
        w2, ms = estimate(values["w1"], values["me"])
        out = JointState()
        out.header.stamp = msg.header.stamp  # the sample this estimate belongs to
        out.name = ["w2", "ms"]
        out.position = [float(w2), float(ms)]
        self.pub.publish(out)


def main() -> None:
    """``python estimate_node.py --name NAME``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--name", default="ext", help="estimator name (letters, digits, _)")
    args, ros_args = ap.parse_known_args()
    rclpy.init(args=ros_args)  # rclpy's handlers: Ctrl-C and TERM end spin()
    node = EstimateNode(args.name)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
