"""Period statistics of a node stepping on wall-clock time (no rclpy in here)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PeriodMonitor", "PeriodSummary"]


@dataclass(frozen=True)
class PeriodSummary:
    """What a node reports of its stepping: period jitter and missed deadlines."""

    ticks: int  # periods stepped
    missed: int  # periods whose deadline passed before their step ran
    jitter_p50: float  # s, |actual period - Ts|
    jitter_p99: float  # s
    jitter_max: float  # s
    period_mean: float  # s

    @property
    def missed_share(self) -> float:
        """Missed deadlines per period due (0..1)."""
        due = self.ticks + self.missed
        return self.missed / due if due else 0.0


class PeriodMonitor:
    """Collects the actual periods of a loop that should step every ``Ts`` s."""

    def __init__(self, Ts: float, capacity: int = 1 << 20) -> None:
        """Keep up to ``capacity`` periods (a ring: the newest win)."""
        self.Ts = Ts
        self._periods = np.zeros(capacity)
        self._n = 0
        self._last: float | None = None
        self.missed = 0

    def tick(self, now: float, skipped: int = 0) -> None:
        """Record a step at wall time ``now`` [s]; ``skipped`` deadlines were missed."""
        if self._last is not None:
            self._periods[self._n % self._periods.size] = now - self._last
            self._n += 1
        self._last = now
        self.missed += skipped

    def summary(self) -> PeriodSummary:
        """Statistics of every period recorded so far."""
        p = self._periods[:min(self._n, self._periods.size)]
        if p.size == 0:
            return PeriodSummary(self._n + (self._last is not None), self.missed, 0.0, 0.0,
                                 0.0, self.Ts)
        jit = np.abs(p - self.Ts)
        return PeriodSummary(self._n + 1, self.missed, float(np.percentile(jit, 50)),
                             float(np.percentile(jit, 99)), float(jit.max()),
                             float(p.mean()))
