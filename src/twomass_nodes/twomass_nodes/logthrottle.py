"""Log lines of a library, rate-limited and summarised (the viewer's Foxglove SDK).

The Foxglove SDK logs through Python's ``logging`` one line per event, so one client
message that subscribes to 400,000 unknown channels, or a client that went away while
messages were being sent ("Broken pipe"), would write as many lines. Here lines that
differ only in their numbers count as one kind: a few of each kind are printed per
window, and the rest are counted and summarised in one line when the window ends.
"""

from __future__ import annotations

import logging
import re
import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["SummaryHandler", "install"]

_NUMBERS = re.compile(r"\d+")


class SummaryHandler(logging.Handler):
    """Prints at most ``per_kind`` lines of a kind and ``total`` lines per window."""

    def __init__(self, stream: TextIO | None = None, *, per_kind: int = 5, total: int = 50,
                 window: float = 10.0, clock: Callable[[], float] = time.monotonic) -> None:
        """Lines go to ``stream`` (stderr); a window is ``window`` seconds."""
        super().__init__(logging.WARNING)  # what Python prints of a library by default
        self.stream = stream or sys.stderr
        self.per_kind, self.total, self.window, self.clock = per_kind, total, window, clock
        self._start = clock()
        self._counts: dict[str, int] = {}
        self._shown = 0
        self._hidden = 0

    def emit(self, record: logging.LogRecord) -> None:
        """Print the line, or count it."""
        try:
            msg = record.getMessage()
        except Exception:  # a record that does not format: count it, do not fail
            msg = str(record.msg)
        now = self.clock()
        if now - self._start >= self.window:
            self.summarise()
            self._start = now
        kind = _NUMBERS.sub("#", msg)[:100]
        n = self._counts[kind] = self._counts.get(kind, 0) + 1
        if n <= self.per_kind and self._shown < self.total:
            self._shown += 1
            self._write(msg[:500])
        else:
            self._hidden += 1

    def summarise(self) -> None:
        """One line per kind whose lines were counted, not printed; starts a new window."""
        if self._hidden:
            kinds = sorted(((n - self.per_kind, k) for k, n in self._counts.items()
                            if n > self.per_kind), reverse=True)
            top = "; ".join(f"{n} x '{k}'" for n, k in kinds[:3] if n > 0)
            self._write(f"({self._hidden} more log lines in {self.window:g} s not shown"
                        + (f": {top}" if top else "") + ")")
        self._counts.clear()
        self._shown = self._hidden = 0

    def _write(self, line: str) -> None:
        try:
            self.stream.write(line + "\n")
            self.stream.flush()
        except (OSError, ValueError):
            pass  # stderr gone: nothing to tell anyone

    def close(self) -> None:
        """Summarise what is left, then close."""
        self.summarise()
        super().close()


def install(**kwargs: float) -> SummaryHandler:
    """Route every log record of the process through one ``SummaryHandler``."""
    handler = SummaryHandler(**kwargs)  # type: ignore[arg-type]
    logging.getLogger().addHandler(handler)
    return handler
