"""The viewer's library log lines: a few of each kind, the rest summed up."""

from __future__ import annotations

import io
import logging

from twomass_nodes.logthrottle import SummaryHandler


def test_a_flood_of_one_kind_is_a_few_lines_and_a_summary() -> None:
    """400,000 'unknown channel' lines and 60,000 'Broken pipe' lines: a dozen lines."""
    now = [0.0]
    out = io.StringIO()
    h = SummaryHandler(out, per_kind=5, window=10.0, clock=lambda: now[0])
    log = logging.getLogger("test_logthrottle")
    log.propagate = False
    log.addHandler(h)
    try:
        for i in range(400_000):
            log.warning("Client 127.0.0.1:%d attempted to subscribe to unknown channel: %d",
                        40000, i)
        for _ in range(60_000):
            log.warning("Error sending message: Broken pipe (os error 32)")
        now[0] = 11.0
        log.warning("Client 127.0.0.1:40001 attempted to subscribe to unknown channel: 1")
        h.close()
    finally:
        log.removeHandler(h)
    lines = out.getvalue().splitlines()
    assert len(lines) <= 13, lines
    summary = next(ln for ln in lines if ln.startswith("("))
    assert "459990 more log lines" in summary and "Broken pipe" in summary
