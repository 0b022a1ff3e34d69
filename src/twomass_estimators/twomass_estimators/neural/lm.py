"""Levenberg-Marquardt training as MATLAB's trainlm, with restarts and validation selection.

Each epoch solves (J'J + mu I) dtheta = J'e for the unmasked weights, tries larger mu
until the sum of squared errors drops (mu *= mu_inc) and relaxes mu after a success
(mu *= mu_dec). A run keeps the weights with the lowest validation error it met.
Restarts draw new Nguyen-Widrow weights from seed + restart; the best on validation wins.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from twomass_common.config import param
from twomass_estimators.neural.nets import NetSpec

__all__ = ["LMConfig", "LMResult", "best_of", "fit", "train_restarts"]


@dataclass(frozen=True)
class LMConfig:
    """Settings of the optimiser (defaults as trainlm where it has one)."""

    epochs: int = param(400, "most LM epochs per restart", lo=1)
    mu: float = param(1e-3, "initial damping mu", lo=0.0, lo_open=True)
    mu_dec: float = param(0.1, "mu factor after a successful step", lo=0.0, lo_open=True)
    mu_inc: float = param(10.0, "mu factor after a failed step", lo=1.0, lo_open=True)
    mu_max: float = param(1e10, "stop when mu exceeds this", lo=0.0, lo_open=True)
    min_grad: float = param(1e-12, "stop when the gradient norm falls below this", lo=0.0)
    rel_tol: float = param(1e-7, "stop when 20 epochs lowered the error by less than this "
                           "fraction", lo=0.0)
    max_fail: int = param(40, "stop after this many epochs without a better validation "
                          "error (trainlm: 6)", lo=1)
    restarts: int = param(6, "independent initialisations", lo=1)
    seed: int = param(0, "seed of the initial weights", lo=0)


@dataclass
class LMResult:
    """A trained weight vector and how training went."""

    theta: np.ndarray
    train_mse: float  # normalised units
    val_mse: float
    epochs: int
    restart: int = 0
    log: list[float] = field(default_factory=list)


def _sse(spec: NetSpec, theta: torch.Tensor, X: torch.Tensor, y: torch.Tensor,
         sw: torch.Tensor | None = None) -> float:
    r = y - spec.forward(theta, X)
    if sw is not None:
        r = sw * r
    return float(r @ r)


def _sqrt_weights(w: np.ndarray | None, n: int) -> torch.Tensor | None:
    if w is None:
        return None
    a = np.asarray(w, dtype=np.float64)
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"row weights of shape {a.shape}: expected {n} finite weights >= 0")
    return torch.from_numpy(np.sqrt(a))


def fit(spec: NetSpec, theta0: np.ndarray, mask: np.ndarray, X: np.ndarray, y: np.ndarray,
        Xv: np.ndarray, yv: np.ndarray, cfg: LMConfig, *, weights: np.ndarray | None = None,
        val_weights: np.ndarray | None = None) -> LMResult:
    """Train from ``theta0``; masked weights stay 0; returns the best-validation weights.

    ``weights`` (and ``val_weights`` for the validation rows) weigh each row's squared
    error; without them every row counts alike (trainlm). Reweighted rounds of this fit
    minimise other measures than the squared error (``train``: eq. 12's absolute error).
    """
    Xt = torch.from_numpy(np.ascontiguousarray(X, dtype=np.float64))
    yt = torch.from_numpy(np.ascontiguousarray(y, dtype=np.float64))
    Xvt = torch.from_numpy(np.ascontiguousarray(Xv, dtype=np.float64))
    yvt = torch.from_numpy(np.ascontiguousarray(yv, dtype=np.float64))
    sw = _sqrt_weights(weights, len(yt))
    swv = _sqrt_weights(val_weights, len(yvt))
    m = torch.from_numpy(np.asarray(mask, dtype=bool))
    act = torch.nonzero(m).ravel()
    theta = torch.from_numpy(np.asarray(theta0, dtype=np.float64) * np.asarray(mask, float))
    n, nv = max(len(yt), 1), max(len(yvt), 1)
    mu = cfg.mu
    eye = torch.eye(len(act), dtype=torch.float64)
    yhat, J = spec.jacobian(theta, Xt)
    e = yt - yhat
    if sw is not None:
        e, J = sw * e, J * sw
    E = float(e @ e)
    best = (_sse(spec, theta, Xvt, yvt, swv), theta.clone(), E)
    fails, log, epochs = 0, [E / n], 0
    for epoch in range(1, cfg.epochs + 1):
        epochs = epoch
        Ja = J[act] if len(act) < J.shape[0] else J  # [P_active, N]
        A = Ja @ Ja.T
        g = Ja @ e
        if float(torch.linalg.vector_norm(g)) < cfg.min_grad:
            break
        stepped = False
        while mu <= cfg.mu_max:
            L, info = torch.linalg.cholesky_ex(A + mu * eye)
            if int(info) == 0:
                dp = torch.cholesky_solve(g[:, None], L)[:, 0]
                trial = theta.clone()
                trial[act] += dp
                e_new = yt - spec.forward(trial, Xt)
                if sw is not None:
                    e_new = sw * e_new
                E_new = float(e_new @ e_new)
                if np.isfinite(E_new) and E_new < E:
                    theta, e, E = trial, e_new, E_new
                    J = spec.jacobian(theta, Xt)[1]
                    if sw is not None:
                        J = J * sw
                    mu = max(mu * cfg.mu_dec, 1e-20)
                    stepped = True
                    break
            mu *= cfg.mu_inc
        if not stepped:
            break
        log.append(E / n)
        Ev = _sse(spec, theta, Xvt, yvt, swv)
        if Ev < best[0]:
            best, fails = (Ev, theta.clone(), E), 0
        else:
            fails += 1
            if fails >= cfg.max_fail:
                break
        if len(log) > 20 and log[-21] - log[-1] < cfg.rel_tol * log[-21]:
            break
    return LMResult(best[1].numpy().copy(), best[2] / n, best[0] / nv, epochs, 0, log)


def train_restarts(spec: NetSpec, mask: np.ndarray, X: np.ndarray, y: np.ndarray,
                   Xv: np.ndarray, yv: np.ndarray, cfg: LMConfig, *,
                   init: Callable[[np.random.Generator], np.ndarray] | None = None,
                   progress: Callable[[int, LMResult], None] | None = None,
                   only: int | None = None) -> LMResult:
    """Train ``cfg.restarts`` times from seeded initial weights; keep the best validation.

    ``only``: restart ``only`` alone (its own seed, as in the full loop), so that the
    restarts can run apart and ``best_of`` their results picks the same one.
    """
    results = []
    for r in range(cfg.restarts) if only is None else (only,):
        if not 0 <= r < cfg.restarts:
            raise ValueError(f"restart {r}: expected 0 to {cfg.restarts - 1}")
        rng = np.random.default_rng([cfg.seed, r])
        theta0 = (init or spec.init)(rng)
        res = fit(spec, theta0, mask, X, y, Xv, yv, cfg)
        res.restart = r
        if progress is not None:
            progress(r, res)
        results.append(res)
    return best_of(results)


def best_of(results: Sequence[LMResult]) -> LMResult:
    """The result of the lowest validation error; of equal ones the earliest restart."""
    if not results:
        raise ValueError("no restart results to choose from")
    best = results[0]
    for res in results[1:]:
        if res.val_mse < best.val_mse:
            best = res
    return best
