"""``twomass bag import``: a measured run from a CSV or MATLAB file into a run bag.

The file's columns become the contract's topics at the file's own time stamps:
``/twomass/measurement`` (w1, me and, where the load has an encoder, w2),
``/twomass/command`` (me_ref), ``/twomass/reference`` (w_ref) and ``/twomass/load``
(mL), each only where the file has the column. Speeds are converted to per unit
(``--units``); torques are expected in per unit already (``--scale`` converts them).

Every check is made before anything is written, and the bag is written under a
temporary name next to its destination and renamed into place at the end: a refused
or failed import leaves no bag, partial or empty.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twomass_bags.bagio import IMPORT_SOURCE, RunWriter, string_message
from twomass_bags.codec import JointStateCodec
from twomass_common import topics
from twomass_common.errors import BagError, ConfigError

__all__ = ["IMPORT_SOURCE", "SIGNALS", "UNITS", "ImportSpec", "Table", "import_file",
           "parse_pairs", "read_table"]

# Signals a file may hold; w1 and me are required, the others taken where present.
SIGNALS = ("w1", "w2", "me", "me_ref", "w_ref", "mL")
REQUIRED = ("w1", "me")
SPEEDS = ("w1", "w2", "w_ref")
# Speed unit -> factor to rad/s (per unit needs none).
UNITS: dict[str, float] = {"rpm": 2.0 * math.pi / 60.0, "rad/s": 1.0, "pu": 1.0}
# Largest relative spread of the sampling period that is still one period.
PERIOD_TOLERANCE = 0.01


@dataclass(frozen=True)
class ImportSpec:
    """How the file's columns map to the run's signals, and their units."""

    time: str = "t"
    mapping: Mapping[str, str] = field(default_factory=dict)  # signal -> file column
    scale: Mapping[str, float] = field(default_factory=dict)  # file column -> factor
    units: str = "pu"
    w_nominal: float | None = None  # in ``units`` (rpm or rad/s)

    def check(self) -> None:
        """Refuse an unknown signal or unit, or a missing nominal speed (one line each)."""
        for sig in self.mapping:
            if sig not in SIGNALS:
                raise ConfigError(f"--map {sig}=...: unknown signal {sig!r} (expected one "
                                  f"of: {', '.join(SIGNALS)})")
        if self.units not in UNITS:
            raise ConfigError(f"--units {self.units!r}: unknown unit (expected one of: "
                              f"{', '.join(UNITS)})")
        if self.units != "pu":
            if self.w_nominal is None:
                raise ConfigError(f"--units {self.units}: expected --w-nominal (the drive's "
                                  f"nominal speed in {self.units}) for the per-unit "
                                  "conversion")
            if not (math.isfinite(self.w_nominal) and self.w_nominal > 0):
                raise ConfigError(f"--w-nominal {self.w_nominal}: expected a finite "
                                  "speed > 0")
        for col, f in self.scale.items():
            if not math.isfinite(f):
                raise ConfigError(f"--scale {col}={f}: expected a finite factor")

    def speed_factor(self) -> float:
        """Factor from the file's speed unit to per unit."""
        if self.units == "pu" or self.w_nominal is None:
            return 1.0
        return 1.0 / self.w_nominal  # w_nominal is in the file's unit

    def w_nominal_rad_s(self) -> float | None:
        """The nominal speed in rad/s (None for per-unit files)."""
        if self.units == "pu" or self.w_nominal is None:
            return None
        return self.w_nominal * UNITS[self.units]


def parse_pairs(text: str | Sequence[str], what: str, *, numbers: bool) -> dict[str, Any]:
    """``A=B,C=D`` (or several such items) as a mapping; malformed is one ConfigError line."""
    items = [text] if isinstance(text, str) else list(text)
    out: dict[str, Any] = {}
    for item in items:
        for part in (p.strip() for p in item.split(",")):
            if not part:
                continue
            key, sep, value = part.partition("=")
            key, value = key.strip(), value.strip()
            if not sep or not key or not value:
                raise ConfigError(f"{what} {part!r}: expected NAME=VALUE")
            if numbers:
                try:
                    out[key] = float(value)
                except ValueError:
                    raise ConfigError(f"{what} {part!r}: expected a number after "
                                      "'='") from None
            else:
                out[key] = value
    return out


@dataclass
class Table:
    """The columns of a file as float arrays, in file order; ``where(i)`` names row i."""

    path: Path
    columns: dict[str, np.ndarray]
    kind: str  # "csv" or "mat"

    def where(self, i: int) -> str:
        """Row ``i`` (0-based data row) as a user reads it."""
        return f"row {i + 1} (line {i + 2})" if self.kind == "csv" else f"row {i + 1}"

    @property
    def rows(self) -> int:
        """Number of data rows."""
        return max((c.size for c in self.columns.values()), default=0)


def _read_csv(p: Path, wanted: Sequence[str]) -> Table:
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            sample = fh.read(4096)
            fh.seek(0)
            try:
                dialect: Any = csv.Sniffer().sniff(sample, delimiters=",;\t ")
            except csv.Error:
                dialect = csv.excel
            rows = [r for r in csv.reader(fh, dialect) if r and any(c.strip() for c in r)]
    except UnicodeDecodeError as exc:
        raise BagError(f"file '{p}': not UTF-8 text (byte {exc.start}); expected a CSV "
                       "file with a header row") from None
    if not rows:
        raise BagError(f"file '{p}' is empty: expected a header row and samples")
    header = [h.strip() for h in rows[0]]
    body = rows[1:]
    if not body:
        raise BagError(f"file '{p}' has a header ({', '.join(header)}) but no samples")
    cols: dict[str, np.ndarray] = {}
    for name in wanted:
        if name not in header:
            continue
        j = header.index(name)
        vals = np.empty(len(body))
        for i, r in enumerate(body):
            try:
                vals[i] = float(r[j])
            except IndexError:
                raise BagError(f"file '{p}' row {i + 1} (line {i + 2}): {len(r)} values, "
                               f"expected {len(header)} (the header's columns)") from None
            except ValueError:
                raise BagError(f"file '{p}' row {i + 1} (line {i + 2}), column {name!r}: "
                               f"{r[j].strip()!r} is not a number") from None
        cols[name] = vals
    return Table(p, _ordered(header, cols), "csv")


def _ordered(header: Sequence[str], cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Every header name (unread columns as empty arrays) in file order."""
    return {h: cols.get(h, np.empty(0)) for h in header}


def _read_mat(p: Path) -> Table:
    import scipy.io

    try:
        data = scipy.io.loadmat(p, squeeze_me=True)
    except NotImplementedError:
        raise BagError(f"file '{p}': MATLAB v7.3 (HDF5) files are not read; save it with "
                       "save(..., '-v7') or export a CSV") from None
    except Exception as exc:  # scipy raises several types for what is not a MAT file
        text = str(exc).strip().splitlines()
        raise BagError(f"file '{p}' is not a readable MAT file ("
                       f"{text[0] if text else type(exc).__name__})") from None
    cols: dict[str, np.ndarray] = {}
    for k, v in data.items():
        if k.startswith("__"):
            continue
        a = np.asarray(v)
        if a.dtype.kind in "biuf" and a.ndim <= 1:
            cols[k] = np.atleast_1d(a).astype(float)
    if not cols or all(c.size == 0 for c in cols.values()):
        raise BagError(f"file '{p}' is empty: expected numeric vectors (one per column)")
    sizes = {k: c.size for k, c in cols.items()}
    return Table(p, cols, "mat") if len(set(sizes.values())) == 1 else _mismatch(p, sizes)


def _mismatch(p: Path, sizes: dict[str, int]) -> Table:
    listed = ", ".join(f"{k} {n}" for k, n in sizes.items())
    raise BagError(f"file '{p}': its vectors differ in length ({listed}); expected one "
                   "length for every column")


def read_table(path: str | Path, wanted: Sequence[str] = ()) -> Table:
    """Read a CSV (header row) or .mat file; CSV columns not in ``wanted`` stay unread."""
    p = Path(path)
    if not p.is_file():
        raise BagError(f"file '{p}' does not exist" if not p.exists() else
                       f"'{p}' is not a file (expected a CSV or .mat file)")
    if p.stat().st_size == 0:
        raise BagError(f"file '{p}' is empty: expected a header row and samples")
    if p.suffix.lower() == ".mat":
        return _read_mat(p)
    return _read_csv(p, wanted)


def _resolve(spec: ImportSpec, header: Sequence[str]) -> dict[str, str]:
    """Signal -> column: the given map, else a column of the signal's own name."""
    out: dict[str, str] = {}
    for sig in SIGNALS:
        col = spec.mapping.get(sig)
        if col is None and sig in header:
            col = sig
        if col is not None:
            out[sig] = col
    return out


def _missing(table: Table, col: str, what: str) -> BagError:
    found = ", ".join(table.columns) or "none"
    return BagError(f"file '{table.path}': no column {col!r} ({what}); the columns found "
                    f"are: {found}")


def _signals(table: Table, spec: ImportSpec) -> tuple[np.ndarray, dict[str, np.ndarray],
                                                        dict[str, str]]:
    """Time [s] and per-unit signals, checked; every problem is one BagError line."""
    header = list(table.columns)
    cols = _resolve(spec, header)
    if spec.time not in table.columns:
        raise _missing(table, spec.time, "the time, --time")
    for sig in (*REQUIRED, *spec.mapping):
        if sig not in cols or cols[sig] not in table.columns:
            raise _missing(table, cols.get(sig, sig), f"signal {sig}, --map {sig}=COL")
    for col in spec.scale:
        if col not in table.columns:
            raise _missing(table, col, f"--scale {col}=...")
    used = [spec.time, *cols.values()]
    for col in used:
        a = table.columns[col]
        if a.size == 0 and table.rows:
            raise BagError(f"file '{table.path}': column {col!r} was not read")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            i = int(bad[0])
            raise BagError(f"file '{table.path}' {table.where(i)}, column {col!r}: {a[i]} "
                           f"(expected finite values; {bad.size} such values)")
    t = table.columns[spec.time] * spec.scale.get(spec.time, 1.0)
    if t.size < 2:
        raise BagError(f"file '{table.path}': {t.size} sample (expected at least 2)")
    dt = np.diff(t)
    back = np.flatnonzero(dt <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise BagError(f"file '{table.path}' {table.where(i)}: time {spec.time!r} = {t[i]!r} "
                       f"s after {t[i - 1]!r} s (expected strictly increasing time)")
    Ts = float(np.median(dt))
    dev = np.abs(dt - Ts) / Ts
    worst = int(np.argmax(dev))
    if dev[worst] > PERIOD_TOLERANCE:
        raise BagError(f"file '{table.path}' {table.where(worst + 1)}: sampling period "
                       f"{dt[worst]:.6g} s where it is {Ts:.6g} s elsewhere (expected a "
                       f"period that varies by at most {PERIOD_TOLERANCE:.0%}; resample "
                       "the file first)")
    if t[0] < 0:
        raise BagError(f"file '{table.path}': time starts at {t[0]!r} s (expected t >= 0; "
                       "shift the time column)")
    out: dict[str, np.ndarray] = {}
    k = spec.speed_factor()
    for sig, col in cols.items():
        v = table.columns[col] * spec.scale.get(col, 1.0)
        out[sig] = v * k if sig in SPEEDS else v
        if not bool(np.all(np.isfinite(out[sig]))):
            raise BagError(f"file '{table.path}': column {col!r} overflows when scaled "
                           "(expected finite per-unit values)")
    return t, out, cols


def _blocks(t_ns: np.ndarray, sig: dict[str, np.ndarray]) -> list[tuple[str, np.ndarray]]:
    """The topics of an imported run, each with only the columns the file has."""
    blocks = []
    meas = tuple(n for n in topics.MEASUREMENT_NAMES if n in sig)
    blocks.append((topics.MEASUREMENT, JointStateCodec(meas).encode_rows(
        t_ns, np.column_stack([sig[n] for n in meas]))))
    if "me_ref" in sig:
        blocks.append((topics.COMMAND, JointStateCodec(("me_ref",), IMPORT_SOURCE)
                       .encode_rows(t_ns, sig["me_ref"][:, None])))
    if "w_ref" in sig:
        blocks.append((topics.REFERENCE, JointStateCodec(topics.REFERENCE_NAMES)
                       .encode_rows(t_ns, sig["w_ref"][:, None])))
    if "mL" in sig:
        blocks.append((topics.LOAD, JointStateCodec(topics.LOAD_NAMES)
                       .encode_rows(t_ns, sig["mL"][:, None])))
    return blocks


def import_file(path: str | Path, out: str | Path, spec: ImportSpec, *,
                storage: str = "mcap") -> dict[str, Any]:
    """Import ``path`` into the new bag ``out``; returns its run_info (with counts)."""
    spec.check()
    dest = Path(out)
    if dest.exists():
        raise BagError(f"output bag '{dest}' already exists (expected a new folder: choose "
                       "another output name or delete that bag)")
    if not dest.absolute().parent.is_dir():
        raise BagError(f"output bag '{dest}': folder '{dest.absolute().parent}' does not "
                       "exist")
    wanted = [spec.time, *spec.mapping.values(), *SIGNALS, *spec.scale]
    table = read_table(path, wanted)
    t, sig, cols = _signals(table, spec)
    t_ns = np.round(t * 1e9).astype(np.int64)
    Ts = float(np.median(np.diff(t)))
    info: dict[str, Any] = {
        "source": IMPORT_SOURCE, "file": str(Path(path).name), "samples": int(t.size),
        "Ts": Ts, "duration_s": float(t[-1] - t[0]), "time": spec.time, "columns": cols,
        "units": spec.units, "w_nominal_rad_s": spec.w_nominal_rad_s(),
        "scale": dict(spec.scale), "signals": sorted(sig),
    }
    blocks = _blocks(t_ns, sig)
    tmp = dest.absolute().parent / f".{dest.name}.import-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    writer = RunWriter(tmp, storage=storage)
    try:
        writer.add(topics.RUN_INFO, topics.STRING)
        for topic, _ in blocks:
            writer.add(topic, topics.JOINT_STATE)
        writer.set_run_info(info)
        writer.write(topics.RUN_INFO, int(t_ns[0]),
                     string_message(json.dumps(info, sort_keys=True)))
        writer.write_samples([b[0] for b in blocks], t_ns, [b[1] for b in blocks])
        writer.close()
        os.rename(tmp, dest)
    except BaseException as exc:
        with contextlib.suppress(Exception):
            writer.close()
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError):
            raise BagError(f"output bag '{dest}': cannot write ({exc.strerror or exc}); no "
                           "bag was kept") from None
        raise
    return {**info, "counts": dict(writer.counts)}
