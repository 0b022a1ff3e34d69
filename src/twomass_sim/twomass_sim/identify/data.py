"""The signals identification works on, from a run bag, with what is missing refused."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twomass_bags.bagio import read_run, sample_table
from twomass_common.errors import BagError

__all__ = ["MIN_SECONDS", "IdentData", "load", "require_excitation"]

# Shortest record: the held-out tail (30 %) must still hold a few speed changes.
MIN_SECONDS = 2.0
MIN_SAMPLES = 500


@dataclass
class IdentData:
    """Per-sample measured signals of one record, p.u.; absent signals are None."""

    path: str
    Ts: float
    w1: np.ndarray
    me: np.ndarray
    w2: np.ndarray | None
    me_ref: np.ndarray | None
    mL: np.ndarray  # zeros where the record has no load torque (load machine off)
    has_mL: bool

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.w1.size)

    def part(self, a: int, b: int) -> IdentData:
        """Samples a..b-1."""
        def cut(x: np.ndarray | None) -> np.ndarray | None:
            return None if x is None else x[a:b]
        return IdentData(self.path, self.Ts, self.w1[a:b], self.me[a:b], cut(self.w2),
                         cut(self.me_ref), self.mL[a:b], self.has_mL)


def _column(cols: dict[str, np.ndarray], name: str) -> np.ndarray | None:
    v = np.asarray(cols[name], dtype=float)
    return v if bool(np.isfinite(v).all()) else None


def load(bag: str | Path) -> IdentData:
    """The measured w1, me (required) and w2, me_ref, mL (where present) of a run bag."""
    run = read_run(bag)
    cols = sample_table(run)
    t = np.asarray(cols["t"], dtype=float)
    if t.size < 2:
        raise BagError(f"bag '{bag}': {t.size} samples; expected a record of at least "
                       f"{MIN_SECONDS:g} s")
    Ts = float(np.round(np.median(np.diff(t)), 12))  # stamps are whole nanoseconds
    w1, me = _column(cols, "w1_meas"), _column(cols, "me_meas")
    if w1 is None or me is None:
        raise BagError(f"bag '{bag}': identification needs the measured w1 and me at every "
                       "sample (/twomass/measurement); they are missing or have gaps")
    mL = np.asarray(cols["mL"], dtype=float)
    has_mL = bool(np.isfinite(mL).all())
    data = IdentData(str(bag), Ts, w1, me, _column(cols, "w2_meas"), _column(cols, "me_ref"),
                     mL if has_mL else np.zeros(t.size), has_mL)
    return data


def require_excitation(d: IdentData, what: str) -> None:
    """Refuse a record too short or without excitation, naming what is missing."""
    secs = d.n * d.Ts
    if d.n < MIN_SAMPLES or secs < MIN_SECONDS:
        raise BagError(f"{what} '{d.path}': {secs:.3g} s ({d.n} samples); expected at "
                       f"least {MIN_SECONDS:g} s and {MIN_SAMPLES} samples (run the ident "
                       "scenario: 10 s)")
    missing = []
    if float(np.std(d.me)) < 0.01:
        missing.append(f"torque excitation (std of me {np.std(d.me):.2g} p.u., expected "
                       ">= 0.01)")
    if float(np.ptp(d.w1)) < 0.05:
        missing.append(f"speed changes (w1 spans {np.ptp(d.w1):.2g} p.u., expected >= 0.05)")
    if not (np.any(d.w1 > 0.02) and np.any(d.w1 < -0.02)):
        missing.append("reversals (w1 never runs both ways beyond 0.02 p.u.; friction is "
                       "told from inertia by the sign change)")
    # Power of the torque above 1/3 of the Nyquist frequency's tenth: a dither.
    spec = np.abs(np.fft.rfft(d.me - d.me.mean())) ** 2
    f = np.fft.rfftfreq(d.n, d.Ts)
    hi = spec[f > 5.0].sum() / max(spec.sum(), 1e-300)
    if hi < 1e-3:
        missing.append(f"broadband torque (only {hi:.1e} of the power of me above 5 Hz, "
                       "expected >= 1e-3: add a dither, as the ident scenario does)")
    if missing:
        raise BagError(f"{what} '{d.path}' cannot be identified: no " + "; no ".join(missing))
