"""The middleware's settings every twomass process starts with."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Final

__all__ = ["PROFILES", "PROFILES_ENV", "use_twomass_profiles"]

# Read by Fast DDS when it creates a process's first participant (in rclpy.init).
PROFILES_ENV: Final = "FASTRTPS_DEFAULT_PROFILES_FILE"
PROFILES: Final = Path(__file__).with_name("fastdds.xml")


def use_twomass_profiles() -> None:
    """Give this process (and what it starts) the project's Fast DDS defaults.

    Call before ``rclpy.init``. A profiles file the user set is kept: theirs wins, and
    discovery and the end of a run are then as slow as Fast DDS's own defaults make them.
    """
    if not os.environ.get(PROFILES_ENV):
        os.environ[PROFILES_ENV] = str(PROFILES)
