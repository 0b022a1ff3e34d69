"""The middleware's settings every twomass process starts with."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Final

__all__ = ["PROFILES", "PROFILES_ENV", "profiles_file", "use_twomass_profiles"]

# Read by Fast DDS when it creates a process's first participant (in rclpy.init).
PROFILES_ENV: Final = "FASTRTPS_DEFAULT_PROFILES_FILE"
PROFILES: Final = Path(__file__).with_name("fastdds.xml")


def profiles_file() -> str:
    """The profiles file a twomass process uses: the user's, else the project's."""
    return os.environ.get(PROFILES_ENV) or str(PROFILES)


def use_twomass_profiles() -> None:
    """Give this process (and what it starts) the project's Fast DDS defaults.

    Call before ``rclpy.init``. A profiles file the user set is kept: theirs wins, and
    discovery and the end of a run are then as slow as Fast DDS's own defaults make them.
    """
    os.environ[PROFILES_ENV] = profiles_file()
