"""The optimisation procedure of the paper's section 4: prune connections one at a time.

1. total error of the network; 2. remove every remaining connection, one at a time,
and compute the error; 3. keep the network with the smallest error; 4. retrain it;
5. repeat from 1; 6. stop when no removal gives a smaller error.

"Error" is eq. 12 on the validation rows. Step 6 is read after retraining: the pruned,
retrained network must have a smaller error than the network it came from. "No
possibility to obtain a smaller error" is checked on the ``tries`` most promising
removals of step 2 (default 3), retrained in order until one helps; ``tries`` = 1 is
the strictly greedy reading (only the best removal of step 3 is retrained).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from twomass_common.config import param, to_dict, validate
from twomass_common.errors import ConfigError, ModelFileError
from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural.dataset import RunArrays, make_dataset
from twomass_estimators.neural.lm import LMConfig, fit
from twomass_estimators.neural.modelfile import NeuralModel, first_non_finite
from twomass_estimators.neural.nets import NetSpec
from twomass_estimators.neural.train import evaluate_rows

__all__ = ["PruneConfig", "PruneStep", "prune"]


@dataclass(frozen=True)
class PruneConfig:
    """Settings of the pruning procedure."""

    tries: int = param(3, "best removals of step 2 retrained before concluding that no "
                       "removal lowers the error (1: strictly greedy)", lo=1)
    min_connections: int = param(1, "never prune below this many connections", lo=1)
    lm: LMConfig = dataclasses.field(
        default_factory=lambda: LMConfig(epochs=150, restarts=1, max_fail=30))


@dataclass
class PruneStep:
    """One line of the pruning log."""

    step: int
    connections: int
    removed: str  # name of the removed connection, e.g. W1[3,2]
    error_removed: float  # eq. 12 [%] right after removal, before retraining
    error: float  # eq. 12 [%] after retraining (validation rows)
    train_error: float  # eq. 12 [%] on the training rows
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """Plain form kept in the model file's ``history``."""
        return dataclasses.asdict(self)


def _names(model: NeuralModel) -> list[str]:
    out = []
    for part, shape in model.arch.shapes().items():
        for idx in np.ndindex(*shape):
            out.append(f"{part}[{','.join(map(str, idx))}]" if part != "b2" else "b2")
    return out


def prune(model: NeuralModel, runs: Sequence[RunArrays], cfg: PruneConfig, *,
          val_runs: Sequence[RunArrays] = (), val_fraction: float = 0.2, seed: int = 0,
          log: Callable[[PruneStep], None] | None = None) -> NeuralModel:
    """Run the section 4 procedure on ``model`` with the data of ``runs``."""
    validate(cfg, "prune")
    if model.arch.arch == "linear":
        raise ConfigError("the linear baseline has no connections to prune (expected an "
                          "ff or cf network)")
    ds = make_dataset(runs, model.design, model.target, val_runs=val_runs,
                      val_fraction=val_fraction, seed=seed)
    norm = model.norm
    Xn = (ds.X - norm.x_offset) / norm.x_scale
    yn = (ds.y - norm.y_offset) / norm.y_scale
    Xt, yt, Xv, yv = Xn[ds.train], yn[ds.train], Xn[ds.val], yn[ds.val]
    spec = NetSpec(model.arch.arch, model.arch.d, model.arch.hidden)
    names = _names(model)

    def err(theta: np.ndarray, X: np.ndarray, y: np.ndarray) -> float:
        # Eq. 12 in p.u.: the normalised error scaled back by the target's scale.
        return eq12(y, spec.predict(theta, X))["eq12_percent"] * norm.y_scale

    theta = model.theta * model.mask
    mask = model.mask.copy() & (theta != 0)
    E = err(theta, Xv, yv)
    if not np.isfinite(E):
        # Nothing can be compared with an infinite error: every removal would "keep" it.
        raise ModelFileError(f"the {model.target} model's error on the validation rows is "
                             f"{E} (expected a finite eq. 12 error: its weights or "
                             "normalisation overflow on this data)")
    history = [PruneStep(0, int(mask.sum()), "", E, E, err(theta, Xt, yt), 0.0)]
    if log is not None:
        log(history[0])
    t_start = time.perf_counter()
    while int(mask.sum()) > cfg.min_connections:
        t0 = time.perf_counter()
        # Step 2: the error with each remaining connection removed in turn.
        active = np.flatnonzero(mask)
        errors = np.empty(active.size)
        for j, c in enumerate(active):
            keep = theta[c]
            theta[c] = 0.0
            errors[j] = err(theta, Xv, yv)
            theta[c] = keep
        accepted = False
        for j in np.argsort(errors, kind="stable")[: cfg.tries]:
            i = int(active[j])
            trial_mask = mask.copy()
            trial_mask[i] = False
            # Step 4: retrain the pruned network from its present weights.
            res = fit(spec, theta * trial_mask, trial_mask, Xt, yt, Xv, yv, cfg.lm)
            E_new = err(res.theta, Xv, yv)
            if E_new < E:
                theta, mask, E = res.theta * trial_mask, trial_mask, E_new
                step = PruneStep(len(history), int(mask.sum()), names[i],
                                 float(errors[j]), E, err(theta, Xt, yt),
                                 round(time.perf_counter() - t0, 3))
                history.append(step)
                if log is not None:
                    log(step)
                accepted = True
                break
        if not accepted:
            break  # step 6: no removal lowers the error
    out = NeuralModel(model.target, model.arch, model.design, model.norm, theta, mask,
                      dict(model.training), {}, [h.to_dict() for h in history])
    out.training["pruning"] = {"bags": ds.bags, "val_bags": ds.val_bags,
                               "settings": to_dict(cfg),
                               "seconds": round(time.perf_counter() - t_start, 2),
                               "connections_before": history[0].connections}
    out.metrics = evaluate_rows(out, ds)
    bad = first_non_finite({"metrics": out.metrics, "weights": out.theta})
    if bad is not None:
        raise ModelFileError(f"the pruned {model.target} model's {bad} is not finite "
                             "(expected finite weights and errors)")
    return out
