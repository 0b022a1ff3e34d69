"""Environment variables the twomass processes pass to each other."""

from __future__ import annotations

from typing import Final

__all__ = ["ENV_CPUS", "ENV_PRIORITY"]

# Set by the launcher (--realtime-priority, --cpus) for the sample node processes, read
# by twomass_nodes.sample_node.realtime_setup: SCHED_FIFO priority, and CPUs as "0,1".
ENV_PRIORITY: Final = "TWOMASS_RT_PRIORITY"
ENV_CPUS: Final = "TWOMASS_CPUS"
