"""Module-level task functions for the engine's tests (a worker imports them by name)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from twomass_common.errors import ConfigError


def square(x: int) -> int:
    """x squared, after a pause that makes the tasks overlap."""
    time.sleep(0.05)
    return x * x


def bad_input(x: int, done: str = "") -> int:
    """Fails on x < 0 as a bad parameter does, else returns x after 0.5 s (and leaves a
    file named x in the folder ``done``, if given)."""
    if x < 0:
        raise ConfigError(f"x = {x}: expected >= 0")
    time.sleep(0.5)
    if done:
        (Path(done) / str(x)).touch()
    return x


def broken(x: int) -> int:
    """Fails as a fault of ours would."""
    raise ZeroDivisionError("division by zero")


def pid(x: int) -> int:
    """The id of the process that ran the task."""
    time.sleep(0.2)
    return os.getpid()
