"""Training data from run bags: eq. 10 inputs from the MEASURED w1, me; targets from the state.

A dataset keeps its rows per bag (so the history never runs across two runs) and the
normalisation that training computes on it travels with the model. Numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twomass_bags.bagio import read_run, sample_table
from twomass_common import topics
from twomass_common.errors import BagError, ConfigError
from twomass_estimators.neural.features import InputDesign
from twomass_estimators.neural.norm import TARGETS, Normalisation

__all__ = ["TARGETS", "Dataset", "Normalisation", "RunArrays", "load_runs", "make_dataset"]

_TOPICS = (topics.STATE, topics.MEASUREMENT, topics.REFERENCE, topics.COMMAND, topics.LOAD)


@dataclass
class RunArrays:
    """The per-sample columns of one run that estimators are trained and judged on."""

    path: str
    preset: str
    t: np.ndarray  # s
    w1: np.ndarray  # p.u., measured (encoder)
    me: np.ndarray  # p.u., measured (torque sensor / current)
    w2: np.ndarray  # p.u., true load speed
    ms: np.ndarray  # p.u., true shaft torque
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def target(self, name: str) -> np.ndarray:
        """True values of ``name`` (w2 or ms)."""
        if name not in TARGETS:
            raise ConfigError(f"target {name!r}: expected one of {', '.join(TARGETS)}")
        return self.w2 if name == "w2" else self.ms


def load_runs(bags: Sequence[str | Path], *, gaps: bool = False) -> list[RunArrays]:
    """Read bags into per-sample arrays; a run without usable samples is a BagError.

    A measurement missing from a sample (a real-time run that missed it, or
    ``simulate --drop-samples``) is refused unless ``gaps``: then w1 and me are NaN there.
    """
    if not bags:
        raise ConfigError("no bag given (expected --bag BAG, repeatable)")
    out = []
    for bag in bags:
        run = read_run(bag, topic_names=_TOPICS)
        cols = sample_table(run)
        arr = RunArrays(str(bag), str(run.info.get("preset", "")), np.asarray(cols["t"]),
                        np.asarray(cols["w1_meas"]), np.asarray(cols["me_meas"]),
                        np.asarray(cols["w2"]), np.asarray(cols["ms"]),
                        {k: np.asarray(cols[k]) for k in ("w_ref", "mL", "w2_meas")})
        bad = ~(np.isfinite(arr.w1) & np.isfinite(arr.me))
        if bad.all():
            raise BagError(f"bag '{bag}': no sample has a finite measurement")
        if bad.any() and not gaps:
            # A gap in the measurements breaks every window across it: refuse, say where.
            k = int(np.argmax(bad))
            raise BagError(f"bag '{bag}': measurement missing or not finite at t = "
                           f"{arr.t[k]:.4f} s (sample {k}); expected a complete run")
        if arr.t.size < 2:
            raise BagError(f"bag '{bag}': {arr.t.size} samples (expected a run of at "
                           "least 2)")
        out.append(arr)
    return out


@dataclass
class Dataset:
    """Inputs X [N, d] and target y [N] in p.u., split into training and validation rows."""

    design: InputDesign
    target: str
    X: np.ndarray
    y: np.ndarray
    train: np.ndarray  # bool [N]
    bags: list[str]
    val_bags: list[str]

    @property
    def val(self) -> np.ndarray:
        """Validation rows."""
        return ~self.train


def _rows(runs: Sequence[RunArrays], design: InputDesign, target: str) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
    Xs, ys = [], []
    for r in runs:
        X = design.features(r.w1, r.me)
        y = r.target(target)
        ok = np.isfinite(y)
        Xs.append(X[ok])
        ys.append(y[ok])
    return np.concatenate(Xs), np.concatenate(ys)


def make_dataset(runs: Sequence[RunArrays], design: InputDesign, target: str, *,
                 val_runs: Sequence[RunArrays] = (), val_fraction: float = 0.2,
                 block: int = 500, seed: int = 0) -> Dataset:
    """Rows of eq. 10 (or ``design``) for ``target``; validation from ``val_runs`` or blocks.

    Without validation runs, every row of randomly chosen blocks of ``block`` samples
    is held out (``val_fraction`` of the blocks), so validation covers every part of
    the profile rather than its end only.
    """
    if target not in TARGETS:
        raise ConfigError(f"target {target!r}: expected one of {', '.join(TARGETS)}")
    X, y = _rows(runs, design, target)
    if not len(y):
        raise BagError(f"no true value of {target} in {', '.join(r.path for r in runs)} "
                       "(a measured run has no shaft torque ms, and w2 only with a load "
                       "encoder); expected a run that holds the target")
    if val_runs:
        Xv, yv = _rows(val_runs, design, target)
        train = np.concatenate([np.ones(len(y), bool), np.zeros(len(yv), bool)])
        X, y = np.concatenate([X, Xv]), np.concatenate([y, yv])
    else:
        if not (0.0 < val_fraction < 1.0):
            raise ConfigError(f"validation fraction = {val_fraction}: expected 0 < f < 1")
        nb = -(-len(y) // block)
        rng = np.random.default_rng(seed)
        held = rng.random(nb) < val_fraction
        if not held.any():
            held[rng.integers(nb)] = True
        if held.all():
            held[0] = False
        train = ~np.repeat(held, block)[: len(y)]
    if train.sum() < 10 or (~train).sum() < 1:
        raise BagError(f"{train.sum()} training and {(~train).sum()} validation samples: "
                       "expected longer runs")
    return Dataset(design, target, X, y, train, [r.path for r in runs],
                   [r.path for r in val_runs])
