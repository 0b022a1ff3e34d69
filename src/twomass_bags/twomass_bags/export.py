"""``twomass bag export``: one CSV row per control sample."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from twomass_bags.bagio import read_run, sample_table
from twomass_common.errors import BagError

__all__ = ["export_csv"]


def export_csv(bag: str | Path, out: str | Path) -> int:
    """Write the sample table of ``bag`` to ``out``; returns the number of rows."""
    cols = sample_table(read_run(bag))
    names = list(cols)
    n = len(cols["t"])
    try:
        fh = open(out, "w", newline="", encoding="utf-8")  # noqa: SIM115
    except OSError as exc:
        raise BagError(f"cannot write CSV '{out}' ({exc.strerror})") from None
    with fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(n):
            row = []
            for name in names:
                v = cols[name][i]
                if isinstance(v, str):
                    row.append(v)
                elif math.isnan(v):
                    row.append("")  # a sample the topic lacks: visible, not invented
                else:
                    row.append(repr(float(v)))
            w.writerow(row)
    return n
