"""QoS profiles of the topic contract."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["CLOCK_QOS", "DIAGNOSTICS_QOS", "EVENTS_QOS", "LATCHED_QOS", "LIVE_QOS", "SAMPLE_DEPTH",
           "SAMPLE_QOS"]

# With KEEP_LAST a reliable writer drops what a slow reader has not acknowledged once
# the depth is exceeded: one second at 1 kHz covers a recorder flushing its bag. The
# same history is handed to a reader matched late (a controller swapping feedback).
SAMPLE_DEPTH = 1000

# Sample topics: nothing may be lost in lockstep, so reliable; transient-local so that a
# reader matched just after a publish still gets that sample (discovery is not atomic).
SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SAMPLE_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)

# A reader that joins a running graph: reliable from its first sample on, no history.
LIVE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SAMPLE_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

# /clock: the lockstep plant owns time; rclpy's own time source subscribes to it with
# its default (reliable, volatile) profile, which this one is compatible with.
CLOCK_QOS = SAMPLE_QOS

# /twomass/run_info: one message per run that any later subscriber still receives.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

# /twomass/events: few messages, every one of which a late reader (a recorder) must get.
EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
