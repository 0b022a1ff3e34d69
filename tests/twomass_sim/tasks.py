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


def sleep_then(seconds: float, x: int) -> tuple[int, float]:
    """x after ``seconds``, with the monotonic time it ended (one clock for the machine)."""
    time.sleep(seconds)
    return x, time.monotonic()


def plus(a: tuple[int, float] | int, y: int) -> tuple[int, float]:
    """The value of ``a`` (a sleep_then result, or a number) plus y, with the time it ran."""
    x = a[0] if isinstance(a, tuple) else a
    return x + y, time.monotonic()


def environ(name: str) -> str | None:
    """The worker's environment variable ``name``."""
    return os.environ.get(name)
