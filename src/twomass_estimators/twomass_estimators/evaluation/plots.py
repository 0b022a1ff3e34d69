"""PNG figures in the manner of the paper's Figs. 5-7 (matplotlib, Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

from twomass_common.files import OutputFiles

matplotlib.use("Agg")
import matplotlib.pyplot as plt

__all__ = ["plot_evaluation", "plot_study"]


def _save(fig: Any, p: Path, files: OutputFiles | None) -> None:
    """Save a figure; through ``files`` (whole or not at all) when given."""
    if files is None:
        fig.savefig(p, dpi=110)
    else:
        with files.open(p, binary=True) as fh:
            fig.savefig(fh, format="png", dpi=110)


def plot_evaluation(ev: Any, out: Path, files: OutputFiles | None = None) -> list[Path]:
    """Per estimator: real and estimated w2 and ms with their errors (Figs. 5-6); eq. 12 bars
    of every estimator (Fig. 7)."""
    run = ev.run
    paths = []
    for name, (w2_hat, ms_hat) in sorted(ev.estimates.items()):
        fig, ax = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
        for col, (sig, x, xh) in enumerate((("w2", run.w2, w2_hat), ("ms", run.ms, ms_hat))):
            ax[0, col].plot(run.t, x, "k", lw=1.0, label=f"{sig} real")
            ax[0, col].plot(run.t, xh, "r--", lw=0.8, label=f"{sig} estimated")
            ax[0, col].set_ylabel(f"{sig} [p.u.]")
            ax[0, col].legend(loc="upper right", fontsize=8)
            ax[1, col].plot(run.t, x - xh, "b", lw=0.7)
            ax[1, col].set_ylabel(f"{sig} - {sig} estimated [p.u.]")
            ax[1, col].set_xlabel("t [s]")
            m = ev.metrics["estimators"][name][sig]
            score = "no true value" if m is None else f"eq. 12 = {m['eq12_percent']:.3f} %"
            ax[0, col].set_title(f"{name}: {sig}, {score}", fontsize=10)
        fig.tight_layout()
        p = out / f"{name}.png"
        _save(fig, p, files)
        plt.close(fig)
        paths.append(p)
    names = sorted(ev.metrics["estimators"])
    if names:
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
        for col, sig in enumerate(("w2", "ms")):
            vals = [(ev.metrics["estimators"][n][sig] or {"eq12_percent": math.nan})
                    ["eq12_percent"] for n in names]
            ax[col].bar(names, vals, color="0.5")
            ax[col].set_ylabel(f"eq. 12 error of {sig} [%]")
            ax[col].tick_params(axis="x", rotation=30)
            for i, v in enumerate(vals):
                ax[col].text(i, v, f"{v:.3f}", ha="center", va="bottom", fontsize=8)
        fig.suptitle(f"estimation errors over {Path(run.path).name} (preset {ev.preset})",
                     fontsize=10)
        fig.tight_layout()
        p = out / "errors.png"
        _save(fig, p, files)
        plt.close(fig)
        paths.append(p)
    return paths


def plot_study(rows: list[dict[str, Any]], out: Path,
               files: OutputFiles | None = None) -> Path:
    """Eq. 12 against hidden units, one line per input window, per target and network."""
    targets = sorted({r["target"] for r in rows})
    archs = sorted({r["arch"] for r in rows})
    fig, ax = plt.subplots(len(targets), len(archs), figsize=(5 * len(archs),
                                                              3.5 * len(targets)),
                           squeeze=False)
    for i, t in enumerate(targets):
        for j, a in enumerate(archs):
            sub = [r for r in rows if r["target"] == t and r["arch"] == a]
            for w in sorted({r["window"] for r in sub}):
                pts = sorted((r["hidden"], r["eq12_percent"]) for r in sub if r["window"] == w)
                ax[i, j].plot([p[0] for p in pts], [p[1] for p in pts], "o-",
                              label=f"window {w}")
            ax[i, j].set_yscale("log")
            ax[i, j].set_xlabel("hidden units")
            ax[i, j].set_ylabel(f"eq. 12 of {t} [%]")
            ax[i, j].set_title(f"{a.upper()} networks, {t}", fontsize=10)
            ax[i, j].legend(fontsize=7)
    fig.tight_layout()
    p = out / "study.png"
    _save(fig, p, files)
    plt.close(fig)
    return p
