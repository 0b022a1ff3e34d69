"""``twomass bag export``: one CSV row per control sample.

The CSV is written next to its destination under a temporary name, synced and renamed
into place, so an error (a full disk, a refused bag) never leaves a partial or empty
file, and an older CSV of that name stays as it was.
"""

from __future__ import annotations

import csv
import errno
import math
import os
from pathlib import Path

from twomass_bags.bagio import read_run, sample_table
from twomass_common.errors import BagError

__all__ = ["export_csv"]


def _why(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "the disk is full"
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "no permission to write there"
    return exc.strerror or str(exc)


def export_csv(bag: str | Path, out: str | Path) -> int:
    """Write the sample table of ``bag`` to ``out``; returns the number of rows."""
    cols = sample_table(read_run(bag))  # refuses non-finite values and repeated stamps
    names = list(cols)
    n = len(cols["t"])
    dest = Path(out)
    if dest.is_dir():
        raise BagError(f"cannot write CSV '{dest}': it is a folder (expected a file name)")
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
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
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, dest)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BagError(f"cannot write CSV '{dest}' ({_why(exc)}); nothing was written") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return n
