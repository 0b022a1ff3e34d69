"""Train one network (or the linear baseline) for one target from run bags.

The optimum a small network can reach: Levenberg-Marquardt from several seeded
Nguyen-Widrow starts, the best on validation data kept (``lm``). The result is a
``NeuralModel`` that carries its bags, settings and metrics.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from twomass_common.config import param, to_dict, validate
from twomass_common.errors import ConfigError
from twomass_estimators.evaluation.metrics import eq12
from twomass_estimators.neural.arch import ARCHS
from twomass_estimators.neural.dataset import Dataset, RunArrays, make_dataset
from twomass_estimators.neural.features import FORMS, InputDesign
from twomass_estimators.neural.lm import LMConfig, LMResult, best_of, fit, train_restarts
from twomass_estimators.neural.modelfile import NeuralModel
from twomass_estimators.neural.nets import NetSpec
from twomass_estimators.neural.norm import TARGETS, Normalisation
from twomass_estimators.neural.observer import ObserverSpec

__all__ = ["Prepared", "TrainConfig", "assemble", "dithered", "eq12", "evaluate_rows",
           "fit_linear", "prepare", "restart", "restarts_of", "train"]

# The input design's defaults are InputDesign's (features.py): one default for eq. 10.
_DESIGN = InputDesign()
LOSSES = ("mse", "mae")
# Floor of |residual| in the weights 1 / |r| of the absolute-error rounds, as a share of
# the median |r|: rows already fitted to within it count as fitted (no division by ~0).
_MAE_FLOOR = 0.1


@dataclass(frozen=True)
class TrainConfig:
    """What to train and how; every field is recorded in the model file."""

    arch: str = param("ff", "ff (feedforwardnet), cf (cascadeforwardnet) or linear")
    target: str = param("w2", "estimated variable: w2 (load speed) or ms (shaft torque)")
    hidden: int = param(8, "hidden tanh units (eq. 11: 8)", lo=1, hi=64)
    window: int = param(_DESIGN.window, "samples (or Laguerre filters) per signal "
                        "(eq. 10: 3)", lo=1, hi=64)
    form: str = param(_DESIGN.form, "input form: raw samples, their differences (same "
                      "information) or laguerre filters")
    block: int = param(_DESIGN.block, "samples per block mean (1: single samples)", lo=1,
                       hi=64)
    pole: float = param(_DESIGN.pole, "Laguerre pole a (laguerre and observer forms)",
                        lo=0.0, hi=1.0)
    observer: str = param("rig", "plant preset whose tuned kalman the observer form runs "
                          "at a constant gain (observer form only)")
    observer_T2: str = param("1", "comma-separated factors on T2: one such filter each "
                             "(observer form only)")
    val_fraction: float = param(0.2, "share of 500-sample blocks held out for validation "
                                "when no validation bag is given", lo=0.0, hi=1.0)
    seed: int = param(0, "seed of the split and the initial weights", lo=0)
    dither_w1: float = param(0.0, "std of white noise added to the measured w1 of the "
                             "training inputs [p.u.] (0: none)", lo=0.0, hi=1.0)
    dither_me: float = param(0.0, "std of white noise added to the measured me of the "
                             "training inputs [p.u.] (0: none)", lo=0.0, hi=1.0)
    lin_init: bool = param(True, "start half of the restarts from the least-squares "
                           "linear map")
    loss: str = param("mse", "what training minimises: mse (Levenberg-Marquardt, trainlm) "
                      "or mae (then reweighted rounds towards eq. 12's mean absolute error)")
    mae_rounds: int = param(4, "reweighted rounds after the restarts (loss mae only)", lo=1,
                            hi=50)
    mae_epochs: int = param(60, "most LM epochs per reweighted round (loss mae only)", lo=1)
    lm: LMConfig = dataclasses.field(default_factory=LMConfig)

    def design(self) -> InputDesign:
        """The input design these settings describe."""
        spec = None
        if self.form == "observer":
            try:
                factors = tuple(float(x) for x in self.observer_T2.split(",") if x.strip())
            except ValueError:
                raise ConfigError(f"observer_T2 {self.observer_T2!r}: expected "
                                  "comma-separated numbers > 0") from None
            spec = ObserverSpec.for_preset(self.observer, factors)
        return InputDesign(self.window, self.form, self.block, self.pole, spec)

    def check(self) -> None:
        """One ConfigError line for a setting out of range."""
        validate(self, "train")
        validate(self.lm, "train.lm")
        if self.arch not in ARCHS:
            raise ConfigError(f"--arch {self.arch!r}: expected one of {', '.join(ARCHS)}")
        if self.target not in TARGETS:
            raise ConfigError(f"--target {self.target!r}: expected one of "
                              f"{', '.join(TARGETS)}")
        if self.form not in FORMS:
            raise ConfigError(f"--form {self.form!r}: expected one of {', '.join(FORMS)}")
        if self.loss not in LOSSES:
            raise ConfigError(f"loss {self.loss!r}: expected one of {', '.join(LOSSES)}")


def evaluate_rows(model: NeuralModel, ds: Dataset) -> dict[str, dict[str, float]]:
    """Eq. 12 on the training and the validation rows of ``ds``."""
    y_hat = model.predict(ds.X)
    return {"train": eq12(ds.y[ds.train], y_hat[ds.train]),
            "val": eq12(ds.y[ds.val], y_hat[ds.val])}


def fit_linear(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares weights of the linear model (theta layout of ``Arch('linear')``)."""
    A = np.c_[np.ones(len(y)), X]
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    return np.asarray(c, dtype=float)


def _record(cfg: TrainConfig, ds: Dataset) -> dict[str, Any]:
    return {"bags": ds.bags, "val_bags": ds.val_bags, "settings": to_dict(cfg),
            "samples": {"train": int(ds.train.sum()), "val": int(ds.val.sum())}}


def dithered(runs: Sequence[RunArrays], cfg: TrainConfig) -> list[RunArrays]:
    """``runs`` with the training inputs' noise of ``cfg`` added (seeded; targets unchanged).

    Noise on the inputs that the targets do not follow teaches the network to pass less
    of it on: a regulariser on its gain from w1 and me to the estimate. That gain is what
    matters when the estimate is fed back, since the controller turns the estimate's
    noise into torque that reaches the inputs again (docs/robustness.md).
    """
    if cfg.dither_w1 == 0.0 and cfg.dither_me == 0.0:
        return list(runs)
    rng = np.random.default_rng([cfg.seed, 0x5EED])
    return [dataclasses.replace(r, w1=r.w1 + cfg.dither_w1 * rng.standard_normal(r.w1.size),
                                me=r.me + cfg.dither_me * rng.standard_normal(r.me.size))
            for r in runs]


def _weights(r: np.ndarray) -> np.ndarray:
    """IRLS weights 1 / max(|r|, floor), mean 1: squared error weighted so is |r|."""
    a = np.abs(r)
    w = 1.0 / np.maximum(a, _MAE_FLOOR * max(float(np.median(a)), 1e-12))
    return w / w.mean()


def _mae_rounds(spec: NetSpec, theta: np.ndarray, X: np.ndarray, y: np.ndarray,
                Xv: np.ndarray, yv: np.ndarray,
                cfg: TrainConfig) -> tuple[np.ndarray, list[dict[str, float]]]:
    """Reweighted LM rounds from ``theta`` towards the least mean absolute error (eq. 12).

    Each round weighs every row's squared error by 1 / |its residual| of the round
    before (iteratively reweighted least squares), so that LM's sum of squares becomes
    the sum of absolute errors at the fixed point. The weights of the best validation
    mean absolute error over the rounds (the first, unweighted fit included) are kept.
    """
    mask = np.ones(spec.size, bool)
    lm = dataclasses.replace(cfg.lm, epochs=cfg.mae_epochs)

    def mae(th: np.ndarray, A: np.ndarray, b: np.ndarray) -> float:
        return float(np.mean(np.abs(b - spec.predict(th, A))))

    best, best_v = theta, mae(theta, Xv, yv)
    log = [{"round": 0, "val_mae": best_v}]
    cur = theta
    for k in range(1, cfg.mae_rounds + 1):
        w = _weights(y - spec.predict(cur, X))
        wv = _weights(yv - spec.predict(cur, Xv))
        cur = fit(spec, cur, mask, X, y, Xv, yv, lm, weights=w, val_weights=wv).theta
        v = mae(cur, Xv, yv)
        log.append({"round": k, "val_mae": v})
        if v < best_v:
            best, best_v = cur, v
    return best, log


@dataclass(frozen=True)
class Prepared:
    """A network's training problem, ready for its restarts (``prepare``).

    Everything a restart needs and nothing it changes: so the restarts of one network
    can run as separate tasks, on any worker, and ``assemble`` picks the same best one
    as ``train`` does in one loop.
    """

    cfg: TrainConfig
    ds: Dataset
    norm: Normalisation
    spec: NetSpec
    Xn: np.ndarray
    yn: np.ndarray
    lin: np.ndarray  # least-squares linear weights (normalised units)


def prepare(runs: Sequence[RunArrays], cfg: TrainConfig, *,
            val_runs: Sequence[RunArrays] = ()) -> Prepared:
    """The dataset, normalisation and linear optimum of ``cfg`` on ``runs``."""
    cfg.check()
    runs = dithered(runs, cfg)
    ds = make_dataset(runs, cfg.design(), cfg.target, val_runs=val_runs,
                      val_fraction=cfg.val_fraction, seed=cfg.seed)
    norm = Normalisation.fit(ds.X[ds.train], ds.y[ds.train])
    Xn = (ds.X - norm.x_offset) / norm.x_scale
    yn = (ds.y - norm.y_offset) / norm.y_scale
    spec = NetSpec(cfg.arch, ds.design.n_inputs, cfg.hidden)
    return Prepared(cfg, ds, norm, spec, Xn, yn, fit_linear(Xn[ds.train], yn[ds.train]))


def restarts_of(cfg: TrainConfig) -> int:
    """How many restarts the network of ``cfg`` needs (none for the linear model)."""
    return 0 if cfg.arch == "linear" else cfg.lm.restarts


def restart(prep: Prepared, r: int) -> LMResult:
    """Restart ``r`` of ``prep``: LM from its own seeded initial weights.

    The first half of the restarts start from the linear optimum, the rest from
    Nguyen-Widrow alone; validation decides between them (``assemble``).
    """
    cfg, ds, spec = prep.cfg, prep.ds, prep.spec
    n_lin = cfg.lm.restarts // 2 if cfg.lin_init else 0

    def init(rng: np.random.Generator) -> np.ndarray:
        k = int(rng.integers(1 << 30))
        if r < n_lin:
            return spec.init_linear(np.random.default_rng(k), prep.lin)
        return spec.init(np.random.default_rng(k))

    return train_restarts(spec, np.ones(spec.size, bool), prep.Xn[ds.train],
                          prep.yn[ds.train], prep.Xn[ds.val], prep.yn[ds.val], cfg.lm,
                          init=init, only=r)


def assemble(prep: Prepared, results: Sequence[LMResult],
             seconds: float | None = None) -> NeuralModel:
    """The model of ``prep`` from its restarts' ``results`` (in restart order): the best
    on validation, then the reweighted rounds of loss mae; ``seconds`` of training."""
    cfg, ds, spec = prep.cfg, prep.ds, prep.spec
    if len(results) != restarts_of(cfg):
        raise ValueError(f"{len(results)} restart results: expected {restarts_of(cfg)}")
    t0 = time.perf_counter()
    info: dict[str, Any] = {}
    if cfg.arch == "linear":
        theta = prep.lin
    else:
        res = best_of(results)
        theta = res.theta
        info = {"restart": res.restart, "epochs": res.epochs, "train_mse": res.train_mse,
                "val_mse": res.val_mse}
        if cfg.loss == "mae":
            theta, info["mae_rounds"] = _mae_rounds(spec, theta, prep.Xn[ds.train],
                                                    prep.yn[ds.train], prep.Xn[ds.val],
                                                    prep.yn[ds.val], cfg)
    model = NeuralModel(cfg.target, spec, ds.design, prep.norm, theta,
                        np.ones(spec.size, bool))
    took = time.perf_counter() - t0 + (seconds or 0.0)
    model.training = {**_record(cfg, ds), "seconds": round(took, 2), "lm": info}
    model.metrics = evaluate_rows(model, ds)
    return model


def train(runs: Sequence[RunArrays], cfg: TrainConfig, *, val_runs: Sequence[RunArrays] = (),
          progress: Callable[[int, LMResult], None] | None = None) -> NeuralModel:
    """Train the network of ``cfg`` on ``runs``; validation from ``val_runs`` or a split."""
    prep = prepare(runs, cfg, val_runs=val_runs)
    t0 = time.perf_counter()
    results = []
    for r in range(restarts_of(cfg)):
        res = restart(prep, r)
        if progress is not None:
            progress(r, res)
        results.append(res)
    return assemble(prep, results, seconds=time.perf_counter() - t0)
