"""The structure study of the paper's section 3: input window and hidden size, FF and CF.

Every cell trains one network on the training bags (the same optimiser as ``train``,
fewer restarts) and scores it with eq. 12 on the test bags, or on the validation rows
when no test bag is given. The table shows what a choice other than 6-8-1 costs.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Sequence
from typing import Any

from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural.dataset import RunArrays
from twomass_estimators.neural.lm import LMConfig
from twomass_estimators.neural.threads import set_threads
from twomass_estimators.neural.train import TrainConfig, train

__all__ = ["format_study", "run_study", "study_cell", "study_configs"]


def study_configs(*, windows: Sequence[int], hiddens: Sequence[int], archs: Sequence[str],
                  targets: Sequence[str], base: TrainConfig, lm: LMConfig
                  ) -> list[TrainConfig]:
    """The cells of a study, one training configuration per (target, arch, window, hidden)."""
    return [dataclasses.replace(base, arch=arch, target=target, window=window, hidden=hidden,
                                lm=lm)
            for target, arch, window, hidden in itertools.product(targets, archs, windows,
                                                                  hiddens)]


def study_cell(runs: Sequence[RunArrays], test_runs: Sequence[RunArrays], cfg: TrainConfig,
               threads: int | None = None) -> dict[str, Any]:
    """One cell (one task of a study): eq. 12, max error, weights, seconds.

    ``threads`` sets torch's threads first, so that the cell's result does not depend on
    the process it runs in.
    """
    if threads is not None:
        set_threads(threads)
    model = train(runs, cfg)
    if test_runs:
        ys, yh = [], []
        for r in test_runs:
            ys.append(r.target(cfg.target))
            yh.append(model.predict(model.design.features(r.w1, r.me)))
        import numpy as np

        score = eq12(np.concatenate(ys), np.concatenate(yh))
    else:
        score = model.metrics["val"]
    return {"target": cfg.target, "arch": cfg.arch, "window": cfg.window,
            "hidden": cfg.hidden, "inputs": model.design.label(),
            "connections": model.connections, "eq12_percent": score["eq12_percent"],
            "max_abs": score["max_abs"], "scored_on": "test" if test_runs else "validation",
            "seconds": model.training.get("seconds")}


def run_study(runs: Sequence[RunArrays], test_runs: Sequence[RunArrays], *,
              windows: Sequence[int], hiddens: Sequence[int], archs: Sequence[str],
              targets: Sequence[str], base: TrainConfig, lm: LMConfig,
              progress: Callable[[dict[str, Any]], None] | None = None
              ) -> list[dict[str, Any]]:
    """One row per (target, arch, window, hidden): eq. 12, max error, weights, seconds."""
    rows = []
    for cfg in study_configs(windows=windows, hiddens=hiddens, archs=archs, targets=targets,
                             base=base, lm=lm):
        row = study_cell(runs, test_runs, cfg)
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def format_study(rows: list[dict[str, Any]]) -> str:
    """Eq. 12 [%] as one grid per target and network: windows down, hidden units across."""
    out = []
    for target in sorted({r["target"] for r in rows}):
        for arch in sorted({r["arch"] for r in rows}):
            sub = [r for r in rows if r["target"] == target and r["arch"] == arch]
            hs = sorted({r["hidden"] for r in sub})
            ws = sorted({r["window"] for r in sub})
            out.append(f"{arch.upper()} {target}: eq. 12 [%] ({sub[0]['scored_on']} data), "
                       "rows = samples per signal, columns = hidden units")
            out.append(f"{'window':>6s} " + " ".join(f"{h:>9d}" for h in hs))
            for w in ws:
                cells = {r["hidden"]: r for r in sub if r["window"] == w}
                out.append(f"{w:6d} " + " ".join(
                    f"{cells[h]['eq12_percent']:9.4f}" if h in cells else f"{'':9s}"
                    for h in hs))
            out.append("")
    return "\n".join(out).rstrip()
