"""Training and pruning with progress bars on stderr (the CLI and train-all share it)."""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["prune_one", "train_one"]


def _bar(total: int, desc: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True)


def train_one(runs: Any, cfg: Any, val_runs: Any = (), *, quiet: bool = False) -> Any:
    """Train with a progress bar over the restarts; returns the model."""
    from twomass_estimators.neural.train import train

    bar = None if quiet or cfg.arch == "linear" else _bar(cfg.lm.restarts,
                                                          f"train {cfg.arch} {cfg.target}")
    best = [float("inf")]

    def progress(r: int, res: Any) -> None:
        best[0] = min(best[0], res.val_mse)
        if bar is not None:
            bar.set_postfix(val_mse=f"{best[0]:.3g}", epochs=res.epochs)
            bar.update(1)

    try:
        return train(runs, cfg, val_runs=val_runs, progress=progress)
    finally:
        if bar is not None:
            bar.close()


def prune_one(model: Any, runs: Any, cfg: Any, val_runs: Any = (), *, echo: bool = True) -> Any:
    """Prune with a progress bar; every step's connections and error are printed."""
    from twomass_estimators.neural.prune import prune

    bar = _bar(model.connections, f"prune {model.arch.arch} {model.target}")

    def log(step: Any) -> None:
        bar.update(1 if step.step else 0)
        bar.set_postfix(connections=step.connections, error=f"{step.error:.4f}%")
        if echo:
            bar.write(f"step {step.step:2d}: {step.connections:2d} connections, "
                      f"eq. 12 {step.error:.4f} % (validation), {step.train_error:.4f} % "
                      f"(training)" + (f", removed {step.removed}" if step.removed else ""))

    s = model.training.get("settings", {})
    try:
        return prune(model, runs, cfg, val_runs=val_runs,
                     val_fraction=float(s.get("val_fraction", 0.2)), seed=int(s.get("seed", 0)),
                     log=log)
    finally:
        bar.close()
