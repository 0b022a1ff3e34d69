"""Environment variables the twomass processes pass to each other."""

from __future__ import annotations

import os
from typing import Final

__all__ = ["ENV_CPUS", "ENV_PRIORITY", "MAX_DOMAIN_ID", "check_environment"]

# Set by the launcher (--realtime-priority, --cpus) for the sample node processes, read
# by twomass_nodes.sample_node.realtime_setup: SCHED_FIFO priority, and CPUs as "0,1".
ENV_PRIORITY: Final = "TWOMASS_RT_PRIORITY"
ENV_CPUS: Final = "TWOMASS_CPUS"

MAX_DOMAIN_ID: Final = 232  # the highest domain whose DDS ports fit in 16 bits (Fast DDS)


def check_environment(env: dict[str, str] | None = None) -> None:
    """Refuse, in one line, what would make ``rclpy.init`` fail with a banner or worse.

    ``ROS_DOMAIN_ID`` must be an integer from 0 to 232; and the ROS logging needs a
    folder: ``ROS_LOG_DIR``, ``ROS_HOME`` or ``HOME``. Here, not beside the session: a
    command checks it before it imports rclpy (``twomass estimator start`` spawns its
    process first).
    """
    from twomass_common.errors import ConfigError
    from twomass_common.loading import shorten

    env = dict(os.environ) if env is None else env
    dom = env.get("ROS_DOMAIN_ID", "0")
    if not (dom.isascii() and dom.isdigit() and int(dom) <= MAX_DOMAIN_ID):
        raise ConfigError(f"ROS_DOMAIN_ID={shorten(dom)}: expected an integer from 0 to "
                          f"{MAX_DOMAIN_ID}")
    if not any(env.get(k) for k in ("ROS_LOG_DIR", "ROS_HOME", "HOME")):
        raise ConfigError("HOME is not set: ROS keeps its logs under $HOME/.ros (expected "
                          "HOME, or ROS_LOG_DIR naming a folder for them)")
