"""``twomass evaluate``: every available estimator over one recorded run, open loop.

Each estimator sees the run's measured w1 and me sample by sample (as its node would)
and is judged against the true w2 and ms with eq. 12. Shaft-torque estimates are also
compared with the Kalman filter's, the reference the rig itself has (no torque sensor).
"""

from __future__ import annotations

import csv
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twomass_common.errors import ConfigError, TwomassError
from twomass_estimators import registry
from twomass_estimators.base import run_open_loop
from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural.dataset import RunArrays, load_runs

__all__ = ["Evaluation", "evaluate_run", "format_table", "write_outputs"]

REFERENCE = "kalman"  # estimator whose ms the others are also compared with


@dataclass
class Evaluation:
    """Estimates and metrics of every estimator over one run."""

    run: RunArrays
    preset: str
    estimates: dict[str, tuple[np.ndarray, np.ndarray]]  # name -> (w2_hat, ms_hat)
    metrics: dict[str, Any]
    skipped: dict[str, str] = field(default_factory=dict)


def evaluate_run(bag: str | Path, *, names: list[str] | None = None,
                 preset: str | None = None, models: dict[str, str] | None = None
                 ) -> Evaluation:
    """Run ``names`` (default: every available estimator) over the run in ``bag``."""
    run = load_runs([bag])[0]
    use = preset or run.preset or "rig"
    avail = registry.available()
    chosen = names if names else avail
    for n in chosen:
        if n not in avail:
            raise ConfigError(f"unknown estimator {n!r} (expected one of: {', '.join(avail)})")
    estimates: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    skipped: dict[str, str] = {}
    conns: dict[str, int | None] = {}
    for n in chosen:
        try:
            est = registry.create(n, preset=use, model=(models or {}).get(n))
        except TwomassError as exc:
            if names:  # asked for by name: its failure is the user's error
                raise
            skipped[n] = str(exc)
            print(f"twomass: warning: {n} skipped: {exc}", file=sys.stderr)
            continue
        estimates[n] = run_open_loop(est, run.w1, run.me)
        conns[n] = est.connections
    out: dict[str, Any] = {}
    ref = estimates.get(REFERENCE)
    for n, (w2_hat, ms_hat) in estimates.items():
        m: dict[str, Any] = {"w2": eq12(run.w2, w2_hat), "ms": eq12(run.ms, ms_hat),
                             "connections": conns[n]}
        if ref is not None:
            m["ms_vs_kalman"] = eq12(ref[1], ms_hat)
        out[n] = m
    return Evaluation(run, use, estimates, {"estimators": out}, skipped)


def format_table(ev: Evaluation) -> str:
    """The metrics as a fixed-width text table."""
    has_ref = any("ms_vs_kalman" in m for m in ev.metrics["estimators"].values())
    head = (f"{'estimator':12s} {'w2 eq.12 %':>11s} {'w2 max':>8s} {'ms eq.12 %':>11s} "
            f"{'ms max':>8s} {'conn.':>5s}" + (f" {'ms vs kalman %':>15s}" if has_ref else ""))
    lines = [f"run {ev.run.path} (preset {ev.preset}, {ev.run.t.size} samples)", head,
             "-" * len(head)]
    for n, m in sorted(ev.metrics["estimators"].items()):
        c = "-" if m["connections"] is None else str(m["connections"])
        line = (f"{n:12s} {m['w2']['eq12_percent']:11.4f} {m['w2']['max_abs']:8.4f} "
                f"{m['ms']['eq12_percent']:11.4f} {m['ms']['max_abs']:8.4f} {c:>5s}")
        if has_ref:
            line += f" {m['ms_vs_kalman']['eq12_percent']:15.4f}"
        lines.append(line)
    return "\n".join(lines)


def write_outputs(ev: Evaluation, out: str | Path, *, plots: bool = True) -> list[Path]:
    """Write metrics.json, estimates.csv and the PNG plots into folder ``out``."""
    d = Path(out)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"output folder '{d}': cannot create ({exc.strerror})") from None
    written = [d / "metrics.json", d / "estimates.csv"]
    written[0].write_text(json.dumps(ev.metrics, indent=1, allow_nan=True) + "\n")
    names = sorted(ev.estimates)
    cols = [ev.run.t, ev.run.w2, ev.run.ms]
    header = ["t", "w2", "ms"]
    for n in names:
        header += [f"{n}.w2", f"{n}.ms"]
        cols += list(ev.estimates[n])
    table = np.column_stack(cols)
    with written[1].open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in table:
            w.writerow([f"{row[0]:.6f}"] + [f"{v:.7g}" for v in row[1:]])
    if plots:
        from twomass_estimators.evaluation.plots import plot_evaluation

        written += plot_evaluation(ev, d)
    return written
