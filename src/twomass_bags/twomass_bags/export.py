"""``twomass bag export``: one CSV row per control sample.

The CSV is written next to its destination under a temporary name, synced and renamed
into place, so an error (a full disk, a refused bag) never leaves a partial or empty
file; an existing file is replaced only with ``--force`` (docs/files.md).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from twomass_bags.bagio import read_run, sample_table
from twomass_common.errors import BagError
from twomass_common.files import OutputFiles

__all__ = ["export_csv"]


def export_csv(bag: str | Path, out: str | Path, *, force: bool = False) -> int:
    """Write the sample table of ``bag`` to ``out``; returns the number of rows.

    ``out`` follows the output rules of ``twomass_common.files``: a new file, or with
    ``force`` a regular file to replace, never a link, a device or a FIFO.
    """
    files = OutputFiles("CSV", force=force, error=BagError)
    files.check(out)  # before the bag is read
    cols = sample_table(read_run(bag))  # refuses non-finite values and repeated stamps
    names = list(cols)
    n = len(cols["t"])
    with files, files.open(out, newline="") as fh:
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
