"""The topic contract shared by the ROS graph and the offline simulator (docs/topics.md).

Every sample-synchronous topic is a ``sensor_msgs/msg/JointState`` whose
``header.stamp`` is the sample time t_k = k Ts, whose ``name`` lists the signals in a
fixed order and whose ``position`` carries their values in per unit; ``velocity`` and
``effort`` stay empty. One fixed layout per topic lets the simulator serialise a whole
run at once and lets readers decode it at once.
"""

from __future__ import annotations

from typing import Final

__all__ = [
    "CLOCK",
    "COMMAND",
    "COMMAND_NAMES",
    "DIAGNOSTICS",
    "ESTIMATE_NAMES",
    "ESTIMATE_NOT_VALID",
    "ESTIMATE_PREFIX",
    "EVENTS",
    "JOINT_STATE",
    "LAUNCH_HOSTS",
    "LOAD",
    "LOAD_NAMES",
    "MEASUREMENT",
    "MEASUREMENT_NAMES",
    "RECORDED",
    "REFERENCE",
    "REFERENCE_NAMES",
    "RUN_END",
    "RUN_INFO",
    "STATE",
    "STATE_NAMES",
    "STRING",
    "estimate_frame",
    "estimate_topic",
    "estimator_of",
    "split_estimate_frame",
]

JOINT_STATE: Final = "sensor_msgs/msg/JointState"
STRING: Final = "std_msgs/msg/String"
CLOCK_TYPE: Final = "rosgraph_msgs/msg/Clock"

CLOCK: Final = "/clock"
# Published by the speed reference node.
REFERENCE: Final = "/twomass/reference"
REFERENCE_NAMES: Final = ("w_ref",)
# Published by the plant: what the sensors report (quantised speeds, noisy torque).
MEASUREMENT: Final = "/twomass/measurement"
MEASUREMENT_NAMES: Final = ("w1", "w2", "me")
# Published by the plant: the true state, which no estimator may subscribe to.
STATE: Final = "/twomass/state"
STATE_NAMES: Final = ("w1", "w2", "ms", "mSD", "me", "mL")
# Written by ``twomass bag import`` only: a measured load torque (the simulator and the
# graph keep mL in /twomass/state).
LOAD: Final = "/twomass/load"
LOAD_NAMES: Final = ("mL",)
# Published by the controller; header.frame_id names the feedback source used.
COMMAND: Final = "/twomass/command"
COMMAND_NAMES: Final = ("me_ref", "w2_fb", "ms_fb")
# Published by each estimator on its own topic.
ESTIMATE_PREFIX: Final = "/twomass/estimate/"
ESTIMATE_NAMES: Final = ("w2", "ms")
# Suffix of an estimate's header.frame_id while the estimate is not valid (re-started
# after a gap too long to bridge, not yet settled): never fed back. A valid estimate's
# frame_id is as it always was ("" or the configuration number).
ESTIMATE_NOT_VALID: Final = "~not_valid"
# One std_msgs/String with the JSON record of what made the run.
RUN_INFO: Final = "/twomass/run_info"
# rosgraph_msgs/Clock from the recorder in lockstep: the stamp of the newest measurement
# it has written. The plant waits for it, so a recorder that falls behind is waited for
# instead of losing samples from the writers' history.
RECORDED: Final = "/twomass/recorded"
# std_msgs/String, one JSON record per event of the run (a change of feedback source).
EVENTS: Final = "/twomass/events"
# diagnostic_msgs/DiagnosticArray: period jitter and missed deadlines (real time), faults.
DIAGNOSTICS: Final = "/diagnostics"
# std_msgs/String, latched: the plant's JSON record of how its run ended (samples,
# simulated and wall-clock time), published once before it exits 0.
RUN_END: Final = "/twomass/run_end"
# std_msgs/String, latched, one JSON record per launcher of a run (twomass_bringup.hosts):
# when it started, the coordinator's run record and run id, each joiner's readiness, and
# how the run ended on each host.
LAUNCH_HOSTS: Final = "/twomass/launch/hosts"


def estimate_topic(name: str) -> str:
    """Topic of the estimator called ``name``."""
    return ESTIMATE_PREFIX + name


def estimate_frame(model: str, valid: bool) -> str:
    """The frame_id of an estimate of configuration ``model`` ("" for the first)."""
    return model if valid else model + ESTIMATE_NOT_VALID


def split_estimate_frame(frame_id: str) -> tuple[str, bool]:
    """(configuration, valid) of an estimate's frame_id (``estimate_frame`` inverted)."""
    if frame_id.endswith(ESTIMATE_NOT_VALID):
        return frame_id[:-len(ESTIMATE_NOT_VALID)], False
    return frame_id, True


def estimator_of(topic: str) -> str | None:
    """Name of the estimator publishing on ``topic``, or None for other topics."""
    return topic[len(ESTIMATE_PREFIX):] if topic.startswith(ESTIMATE_PREFIX) else None
