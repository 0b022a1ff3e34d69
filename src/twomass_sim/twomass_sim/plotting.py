"""A picture of one recorded run: speeds, shaft torque and the feedback source over time.

``twomass demo`` and ``twomass report`` draw their run with ``plot_run``; the input is
the sample table of a bag (``twomass_bags.bagio.sample_table``), so a run of the node
graph and one of the offline simulator are drawn by the same code.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from twomass_common.files import write_with

__all__ = ["plot_bag", "plot_run"]


def _feedback_codes(fb: list[str]) -> tuple[np.ndarray, list[str]]:
    """Each sample's feedback source as an index into the sources in order of first use."""
    names = [n for n in dict.fromkeys(fb) if n]
    index = {n: i for i, n in enumerate(names)}
    # A sample without a command (a gap) is NaN: drawn as a gap, never as a source.
    codes = np.array([index[n] if n else np.nan for n in fb], dtype=float)
    return codes, names


def plot_run(table: Mapping[str, Any], out: str | Path, *, title: str = "") -> Path:
    """Write a PNG of the run in ``table``: w_ref, w1, w2; ms and its estimates; feedback."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(table["t"], dtype=float)
    estimators = sorted({k.split(".")[0] for k in table if k.endswith(".ms")})
    fig, ax = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True,
                           gridspec_kw={"height_ratios": [3, 3, 1.2]})
    ax[0].plot(t, table["w_ref"], "k--", lw=1.0, label="w_ref")
    ax[0].plot(t, table["w1"], "b", lw=0.8, label="w1 (motor)")
    ax[0].plot(t, table["w2"], "g", lw=0.9, label="w2 (load)")
    ax[0].set_ylabel("speed [p.u.]")
    ax[1].plot(t, table["ms"], "k", lw=1.0, label="ms true")
    for name in estimators:
        ax[1].plot(t, table[f"{name}.ms"], lw=0.8, ls="--", label=f"ms, {name}")
    ax[1].set_ylabel("shaft torque [p.u.]")
    codes, names = _feedback_codes(list(table["feedback"]))
    ax[2].step(t, codes, where="post", color="C3", lw=1.2)
    ax[2].set_yticks(range(len(names)), names or ["-"])
    ax[2].set_ylim(-0.5, max(len(names), 1) - 0.5)
    ax[2].set_ylabel("feedback")
    ax[2].set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].legend(loc="upper right", fontsize=8)
    if title:
        ax[0].set_title(title, fontsize=10)
    # Fixed margins: tight_layout costs seconds on a loaded machine and gains nothing here.
    fig.subplots_adjust(left=0.11, right=0.98, bottom=0.07, top=0.95, hspace=0.1)
    p = Path(out)
    try:
        write_with(p, lambda fh: fig.savefig(fh, format="png", dpi=100), "figure",
                   force=True)
    finally:
        plt.close(fig)
    return p


def plot_bag(bag: str | Path, out: str | Path | None = None) -> Path:
    """Write the picture of the run recorded in ``bag``; default ``BAG.png`` beside it."""
    from twomass_bags.bagio import read_run, sample_table

    b = Path(bag)
    run = read_run(b)
    target = Path(out) if out is not None else b.with_name(b.name + ".png")
    return plot_run(sample_table(run), target, title=f"run {b.name}")
