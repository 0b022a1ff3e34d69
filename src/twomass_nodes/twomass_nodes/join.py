"""The inputs of one sample, gathered from several topics: the one join every node uses.

Lockstep: a value counts only for the sample whose stamp it carries; once every
required input of sample ``next_t`` is there, ``step(t, values)`` runs, and the join
moves on to the next sample (a repeat, or history a late match replays, is older than
``next_t`` and ignored). Real-time: nothing waits; the node reads the newest value of
each input when its period comes.

The join keeps no ROS objects: the node offers it what its subscriptions receive.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

__all__ = ["SampleJoin", "Step", "Values"]

Values = tuple[float, ...]
# step(t [ns], {input: values}) -> True once sample t is done, False to stop here
# (the node finished, or it holds the sample itself).
Step = Callable[[int, dict[str, Values]], bool]


K = TypeVar("K")
V = TypeVar("V")


def _move(d: dict[K, V], old: K, new: K) -> None:
    d.pop(new, None)
    if old in d:
        d[new] = d.pop(old)


class SampleJoin:
    """Gathers sample k's inputs (lockstep) or keeps the newest of each (real-time)."""

    def __init__(self, step: Step, *, Ts_ns: int, realtime: bool,
                 first_t: int | None = 0) -> None:
        """``first_t`` is the first sample to wait for; None: the first stamp offered."""
        self._step = step
        self.Ts_ns = Ts_ns
        self.realtime = realtime
        self.next_t = first_t
        self.paused = False  # lockstep: gather, but do not step (not started yet)
        self._buf: dict[str, dict[int, Values]] = {}
        self._required: dict[str, bool] = {}
        self._newest: dict[str, tuple[int, Values]] = {}
        # monotonic time the first input of sample next_t arrived (None: none yet)
        self.waiting_since: float | None = None

    def add(self, name: str, *, required: bool = True) -> None:
        """Expect input ``name``; an optional one is passed to ``step`` when it is there."""
        self._buf[name] = {}
        self._required[name] = required
        self._newest.pop(name, None)

    def drop(self, name: str) -> None:
        """Stop expecting ``name``, and forget what was gathered of it."""
        self._buf.pop(name, None)
        self._required.pop(name, None)
        self._newest.pop(name, None)

    def rename(self, old: str, new: str) -> None:
        """Input ``old`` becomes ``new``, with what was gathered of it (``new`` replaced)."""
        _move(self._buf, old, new)
        _move(self._required, old, new)
        _move(self._newest, old, new)

    def offer(self, name: str, t: int, values: Values) -> None:
        """A value of input ``name`` stamped ``t`` [ns] arrived."""
        if self.realtime:
            self._newest[name] = (t, values)
            return
        buf = self._buf.get(name)
        if buf is None:
            return  # an input no longer expected (a feedback source swapped away from)
        if self.next_t is None:
            self.next_t = t
        if t >= self.next_t:
            buf[t] = values
            if t == self.next_t and self.waiting_since is None:
                self.waiting_since = time.monotonic()
            self.try_step()

    def newest(self, name: str) -> tuple[int, Values] | None:
        """Real-time: (stamp, values) of the newest value of ``name``, or None."""
        return self._newest.get(name)

    def has(self, name: str, t: int) -> bool:
        """Lockstep: whether the value of ``name`` for sample ``t`` is here."""
        return t in self._buf.get(name, {})

    def missing(self) -> list[str]:
        """Lockstep: the required inputs of sample ``next_t`` that are not here yet."""
        t = self.next_t
        return [n for n, req in self._required.items() if req and t not in self._buf[n]]

    def require(self, name: str, required: bool) -> None:
        """Make an expected input required (or optional) from the next step on."""
        if name in self._required:
            self._required[name] = required

    def try_step(self) -> None:
        """Lockstep: step every sample whose required inputs are all here, in order."""
        while not self.paused and self.next_t is not None:
            t = self.next_t
            bufs = self._buf
            if not all(t in bufs[n] for n, req in self._required.items() if req):
                return
            values = {n: b.pop(t) for n, b in bufs.items() if t in b}
            if not self._step(t, values):
                return
            self.next_t = t + self.Ts_ns
            self.waiting_since = None
            for b in bufs.values():
                for old in [s for s in b if s < self.next_t]:
                    del b[old]
                if self.next_t in b and self.waiting_since is None:
                    self.waiting_since = time.monotonic()
