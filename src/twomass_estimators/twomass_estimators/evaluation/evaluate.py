"""``twomass evaluate``: every available estimator over one recorded run, open loop.

Each estimator sees the run's measured w1 and me sample by sample (as its node would)
and is judged against the true w2 and ms with eq. 12. Shaft-torque estimates are also
compared with the Kalman filter's, the reference the rig itself has (no torque sensor).
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twomass_common.errors import ConfigError, ModelFileError, TwomassError
from twomass_common.files import OutputFiles, os_reason
from twomass_estimators import registry
from twomass_estimators.base import run_open_loop, run_through_gaps
from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural.dataset import RunArrays, load_runs
from twomass_estimators.neural.modelfile import first_non_finite

__all__ = ["Evaluation", "check_folder", "evaluate_run", "format_table", "write_outputs"]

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
    # The plant presets, each with its shipped model set (without importing the plant).
    from twomass_estimators.neural.register import PRESET_SETS

    if preset is not None and preset not in PRESET_SETS:
        raise ConfigError(f"--preset {preset!r}: unknown preset (expected one of: "
                          f"{', '.join(PRESET_SETS)})")
    avail = registry.available()
    chosen = names if names else avail
    for n in chosen:
        if n not in avail:
            raise ConfigError(f"unknown estimator {n!r} (expected one of: {', '.join(avail)})")
    for n in models or {}:
        if n not in chosen:
            known = ", ".join(chosen) if names else ", ".join(avail)
            raise ConfigError(f"--model {n}=...: {n!r} is not an estimator of this "
                              f"evaluation (expected one of: {known})")
    # A run that missed samples is judged as the graph would have run it: each estimator
    # told of every gap, scored on the samples it delivered a valid estimate for.
    run = load_runs([bag], gaps=True)[0]
    missed = int((~(np.isfinite(run.w1) & np.isfinite(run.me))).sum())
    use = preset or run.preset or "rig"
    estimates: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    skipped: dict[str, str] = {}
    conns: dict[str, int | None] = {}
    judged: dict[str, np.ndarray] = {}  # samples with a valid estimate
    for n in chosen:
        try:
            # Overflow is checked on the estimates below; numpy's warnings would only
            # add lines to the one that names the estimator.
            with np.errstate(all="ignore"):
                est = registry.create(n, preset=use, model=(models or {}).get(n))
        except TwomassError as exc:
            if names:  # asked for by name: its failure is the user's error
                raise
            skipped[n] = str(exc)
            print(f"twomass: warning: {n} skipped: {exc}", file=sys.stderr)
            continue
        with np.errstate(all="ignore"):
            if missed:
                w2_hat, ms_hat, ok = run_through_gaps(est, run.w1, run.me)
            else:
                w2_hat, ms_hat = run_open_loop(est, run.w1, run.me)
                ok = np.ones(run.t.size, dtype=bool)
        _check_finite(n, (models or {}).get(n), run.t[ok], w2_hat[ok], ms_hat[ok])
        estimates[n] = (w2_hat, ms_hat)
        judged[n] = ok
        conns[n] = est.connections
    if not estimates:
        why = "; ".join(f"{k}: {v}" for k, v in skipped.items()) or "none available"
        raise ConfigError(f"no estimator could be evaluated on preset {use!r} ({why})")
    out: dict[str, Any] = {}
    ref = estimates.get(REFERENCE)
    # A measured run (bag import) has no true ms, and w2 only with a load encoder: a
    # target without a single true value is not scored (null), rather than NaN.
    scored = {sig: bool(np.isfinite(x).any()) for sig, x in (("w2", run.w2), ("ms", run.ms))}
    for n, (w2_hat, ms_hat) in estimates.items():
        ok = judged[n]
        m: dict[str, Any] = {
            "w2": eq12(run.w2[ok], w2_hat[ok]) if scored["w2"] else None,
            "ms": eq12(run.ms[ok], ms_hat[ok]) if scored["ms"] else None,
            "connections": conns[n]}
        if missed:
            m["samples_judged"] = int(ok.sum())
        if ref is not None:
            both = ok & judged[REFERENCE]
            m["ms_vs_kalman"] = eq12(ref[1][both], ms_hat[both])
        out[n] = m
    bad = first_non_finite(out)
    if bad is not None:
        raise ConfigError(f"metric {bad} is not finite (the estimates are finite but their "
                          "errors overflow: expected estimates in p.u.)")
    metrics: dict[str, Any] = {"estimators": out}
    if missed:
        metrics["missed_samples"] = missed
    return Evaluation(run, use, estimates, metrics, skipped)


def _check_finite(name: str, model: str | None, t: np.ndarray, w2_hat: np.ndarray,
                  ms_hat: np.ndarray) -> None:
    """Refuse an estimator whose estimates are NaN or infinite: its metrics would be too."""
    for target, v in (("w2", w2_hat), ("ms", ms_hat)):
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            k = int(bad[0])
            src = "its shipped model"
            if model:
                parts = [x.strip() for x in model.split(",")]
                src = (f"model file '{parts[0 if target == 'w2' else 1]}'" if len(parts) == 2
                       else f"model '{model}'")
            raise ModelFileError(
                f"estimator {name!r} ({src}): {target} estimate {v[k]} at sample {k} "
                f"(t = {float(t[k]):.4f} s), {bad.size} of {v.size} not finite (expected "
                "finite estimates; the model's weights or normalisation overflow)")


def format_table(ev: Evaluation) -> str:
    """The metrics as a fixed-width text table."""
    has_ref = any("ms_vs_kalman" in m for m in ev.metrics["estimators"].values())
    head = (f"{'estimator':12s} {'w2 eq.12 %':>11s} {'w2 max':>8s} {'ms eq.12 %':>11s} "
            f"{'ms max':>8s} {'conn.':>5s}" + (f" {'ms vs kalman %':>15s}" if has_ref else ""))
    missed = ev.metrics.get("missed_samples")
    gaps = f", {missed} missed: judged where each estimate is valid" if missed else ""
    lines = [f"run {ev.run.path} (preset {ev.preset}, {ev.run.t.size} samples{gaps})", head,
             "-" * len(head)]
    for n, m in sorted(ev.metrics["estimators"].items()):
        c = "-" if m["connections"] is None else str(m["connections"])
        w2, ms = (("-", "-") if m[s] is None else (f"{m[s]['eq12_percent']:.4f}",
                                                   f"{m[s]['max_abs']:.4f}")
                  for s in ("w2", "ms"))
        line = f"{n:12s} {w2[0]:>11s} {w2[1]:>8s} {ms[0]:>11s} {ms[1]:>8s} {c:>5s}"
        if has_ref:
            line += f" {m['ms_vs_kalman']['eq12_percent']:15.4f}"
        lines.append(line)
    return "\n".join(lines)


def check_folder(out: str | Path, names: list[str], *, force: bool = False) -> Path:
    """Refuse an output folder that is a link or not a folder, or holds one of ``names``."""
    shown = str(out)
    if not shown:
        raise ConfigError("output folder '': expected a folder name")
    d = Path(shown)
    if d.is_symlink():
        raise ConfigError(f"output folder '{shown}' is a symbolic link (outputs are never "
                          "written through a link; expected a folder name)")
    if d.exists() and not d.is_dir():
        raise ConfigError(f"output folder '{shown}' is not a folder")
    files = OutputFiles("output file", force=force)
    for name in names:
        if d.is_dir():
            files.check(d / name)
    return d


def write_outputs(ev: Evaluation, out: str | Path, *, plots: bool = True,
                  force: bool = False) -> list[Path]:
    """Write metrics.json, estimates.csv and the PNG plots into folder ``out``.

    Each file is checked first (an existing one only with ``force``, never a link) and
    all are renamed into place together once every one is complete.
    """
    names = ["metrics.json", "estimates.csv"]
    if plots:
        names += [f"{n}.png" for n in sorted(ev.estimates)]
        names += ["errors.png"] if ev.metrics["estimators"] else []
    d = check_folder(out, names, force=force)
    try:
        text = json.dumps(ev.metrics, indent=1, allow_nan=False)
    except ValueError:
        raise ConfigError(f"metrics of {ev.run.path} hold a non-finite number; "
                          "metrics.json not written") from None
    created = not d.exists()
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"output folder '{out}': cannot create ({os_reason(exc)})") from None
    check_folder(out, names, force=force)
    header = ["t", "w2", "ms"]
    cols = [ev.run.t, ev.run.w2, ev.run.ms]
    for n in sorted(ev.estimates):
        header += [f"{n}.w2", f"{n}.ms"]
        cols += list(ev.estimates[n])
    files = OutputFiles("output file", force=force)
    try:
        _write_all(ev, d, files, text, header, np.column_stack(cols), plots)
    except BaseException:
        if created:
            shutil.rmtree(d, ignore_errors=True)  # a folder made for files never written
        raise
    return [d / n for n in names]


def _write_all(ev: Evaluation, d: Path, files: OutputFiles, text: str, header: list[str],
               table: np.ndarray, plots: bool) -> None:
    with files:
        files.write_text(d / "metrics.json", text + "\n")
        with files.open(d / "estimates.csv", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for row in table:
                w.writerow([f"{row[0]:.6f}"] + [f"{v:.7g}" for v in row[1:]])
        if plots:
            from twomass_estimators.evaluation.plots import plot_evaluation

            plot_evaluation(ev, d, files)
