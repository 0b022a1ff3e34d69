"""Output-error refinement and confidence intervals (scipy.optimize.least_squares).

The model (``model.simulate``: the project's plant kernel with the measured torque as
input) is simulated over the identification record and its w1, w2 compared with the
measured ones; the parameters that minimise the normalised squared error are the
estimates. Their 95 % intervals come from the Jacobian at the optimum,
cov = s^2 (J^T J)^-1 with s^2 the residual variance; the residuals of a real record are
correlated, so the intervals are a lower bound of the uncertainty.

With w1 and me alone (no load encoder) only what the motor side shows is estimated:
T1, T2, Tc (from the resonance and anti-resonance it sees) and the sum of the friction
on both sides, split as in the prior; eps is kept at its prior.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from twomass_plant.params import PlantParams
from twomass_sim.identify import model
from twomass_sim.identify.data import IdentData

__all__ = ["FULL", "MOTOR_ONLY", "Estimate", "fit_percent", "output_error", "simulate_fit",
           "torque_input"]

FULL = ("T1", "T2", "Tc", "eps", "mf1_c", "mf1_v", "mf2_c", "mf2_v")
# The load's share of viscous friction shows only as a twist of the shaft that grows
# with speed; below this many quanta of the measured twist over the record's speed
# range, the split is left to the prior (a stiff shaft hides it).
MIN_VISCOUS_TWIST_QUANTA = 20.0
MOTOR_ONLY = ("T1", "T2", "Tc", "mf_c", "mf_v")  # mf_c, mf_v: both sides together
LOWER = {"T1": 1e-4, "T2": 1e-4, "Tc": 1e-6, "eps": 0.0, "mf1_c": 0.0, "mf1_v": 0.0,
         "mf2_c": 0.0, "mf2_v": 0.0, "mf_c": 0.0, "mf_v": 0.0}


@dataclass
class Estimate:
    """Estimated values, their 95 % half-widths, and what was kept at the prior."""

    params: PlantParams
    values: dict[str, float]
    ci95: dict[str, float]
    kept: dict[str, str] = field(default_factory=dict)  # name -> why
    mSD_0: float = 0.0
    cost: float = math.nan
    nfev: int = 0


def torque_input(me: np.ndarray) -> np.ndarray:
    """The torque held over each period: the mean of the samples at both ends."""
    u = me.astype(float).copy()
    u[:-1] = 0.5 * (me[:-1] + me[1:])
    return u


def fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """NRMSE fit as MATLAB's ``compare``: 100 (1 - |y - y_hat| / |y - mean y|) %."""
    den = float(np.linalg.norm(y - y.mean()))
    return 100.0 * (1.0 - float(np.linalg.norm(y - y_hat)) / den) if den > 0 else math.nan


def _values(names: tuple[str, ...], q: np.ndarray, prior: PlantParams) -> dict[str, float]:
    v = dict(zip(names, (float(x) for x in q), strict=False))
    for kind in ("c", "v"):  # a sum of both sides: split as the prior splits it
        if f"mf_{kind}" in v:
            tot = getattr(prior, f"mf1_{kind}") + getattr(prior, f"mf2_{kind}")
            share = getattr(prior, f"mf1_{kind}") / tot if tot > 0 else 0.5
            total = v.pop(f"mf_{kind}")
            v[f"mf1_{kind}"], v[f"mf2_{kind}"] = total * share, total * (1 - share)
    return v


def measured_twist(d: IdentData) -> np.ndarray:
    """Angle between the shafts since sample 0 over w_N [p.u. s], from the encoder speeds."""
    assert d.w2 is not None
    out = np.zeros(d.n)
    out[1:] = np.cumsum(d.w1[1:] - d.w2[1:]) * d.Ts
    return out


def _stack(y: np.ndarray, d: IdentData, scales: tuple[float, float, float]) -> np.ndarray:
    """Normalised residuals of w1, and of w2 and the twist where the load has an encoder."""
    r1 = (y[:, 0] - d.w1) / scales[0]
    if d.w2 is None:
        return r1
    return np.concatenate([r1, (y[:, 1] - d.w2) / scales[1],
                           (y[:, 2] - measured_twist(d)) / scales[2]])


def _scales(d: IdentData) -> tuple[float, float, float]:
    s1 = max(float(np.std(d.w1)), 1e-6)
    if d.w2 is None:
        return s1, 1.0, 1.0
    return s1, max(float(np.std(d.w2)), 1e-6), max(float(np.std(measured_twist(d))), 1e-9)


def simulate_fit(p: PlantParams, d: IdentData, mSD_0: float) -> np.ndarray:
    """Model w1, w2 [n, 2] over record ``d`` from its first measured speeds."""
    w2_0 = float(d.w2[0]) if d.w2 is not None else float(d.w1[0])
    return model.simulate(p, torque_input(d.me), d.mL, float(d.w1[0]), w2_0, mSD_0)


def best_initial(p: PlantParams, d: IdentData, guess: float = 0.0) -> float:
    """The initial shaft torque that fits ``d`` best (``compare`` estimates it too)."""
    r = _residual_fn(p, d)
    sol = optimize.least_squares(lambda q: r(float(q[0])), [guess], max_nfev=20,
                                 x_scale=[0.05])
    return float(sol.x[0])


def _residual_fn(p: PlantParams, d: IdentData):  # type: ignore[no-untyped-def]
    sc = _scales(d)

    def r(m0: float) -> np.ndarray:
        return _stack(simulate_fit(p, d, m0), d, sc)
    return r


def viscous_split_visible(d: IdentData, start: PlantParams) -> bool:
    """Whether the load's viscous friction twists the shaft by enough encoder quanta."""
    assert d.w2 is not None
    steps = np.diff(np.unique(np.round(d.w1, 12)))
    quantum = float(steps[steps > 0].min()) * d.Ts if steps.size else 0.0
    twist = start.Tc * (start.mf1_v + start.mf2_v) * float(np.ptp(d.w2))
    return quantum <= 0 or twist >= MIN_VISCOUS_TWIST_QUANTA * quantum


def output_error(d: IdentData, start: PlantParams, prior: PlantParams, *,
                 mSD_0: float = 0.0, max_nfev: int = 40) -> Estimate:
    """Refine ``start`` by output error on record ``d``; prior fills what is not estimated."""
    names = FULL if d.w2 is not None else MOTOR_ONLY
    first = [getattr(start, n) if not n.startswith("mf_") else
             getattr(start, "mf1_" + n[3:]) + getattr(start, "mf2_" + n[3:]) for n in names]
    q0 = np.array([*first, mSD_0])
    lo = np.array([LOWER[n] for n in names] + [-np.inf])
    hi = np.full(q0.size, np.inf)
    q0 = np.clip(q0, lo, hi)
    sc = _scales(d)
    u = torque_input(d.me)
    w2_0 = float(d.w2[0]) if d.w2 is not None else float(d.w1[0])

    def params_of(q: np.ndarray) -> PlantParams:
        return model.with_values(start, _values(names, q[:-1], prior))

    def residual(q: np.ndarray) -> np.ndarray:
        y = model.simulate(params_of(q), u, d.mL, float(d.w1[0]), w2_0, float(q[-1]))
        return _stack(y, d, sc)

    scale = np.maximum(np.abs(q0), [1e-3 if n.endswith(("_c", "_v")) or n == "eps" else 1e-4
                                    for n in names] + [1e-2])
    sol = optimize.least_squares(residual, q0, bounds=(lo, hi), x_scale=scale,
                                 diff_step=1e-4, max_nfev=max_nfev)
    J, res = sol.jac, sol.fun
    dof = max(res.size - q0.size, 1)
    s2_res = float(res @ res) / dof
    try:
        cov = np.linalg.pinv(J.T @ J) * s2_res
        half = 1.96 * np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        half = np.full(q0.size, np.nan)
    values = _values(names, sol.x[:-1], prior)
    ci = _values(names, half[:-1], prior) if names == FULL else {
        n: float(h) for n, h in zip(names, half[:-1], strict=False)}
    kept: dict[str, str] = {}
    fitted = dataclasses.replace(start, **values)  # type: ignore[arg-type]
    if names == FULL and not viscous_split_visible(d, fitted):
        # The outputs hardly depend on the split here (that is why it cannot be seen), so
        # the estimated sum is kept and split as the prior splits it.
        total = values["mf1_v"] + values["mf2_v"]
        values.update(_values(("mf_v",), np.array([total]), prior))
        ci["mf_v"] = math.hypot(ci.pop("mf1_v"), ci.pop("mf2_v"))
        kept = {"mf1_v": "split of the viscous friction between the sides: the shaft is too "
                         "stiff for its twist to show it; the sum mf_v is estimated, split as "
                         "the prior", "mf2_v": "as mf1_v"}
    if d.w2 is None:
        kept = {"eps": "the backlash shows on the load side only (no w2)",
                "mf1_c": "split of the friction between the sides (no w2): the sum is "
                         "estimated, split as the prior",
                "mf2_c": "as mf1_c", "mf1_v": "as mf1_c", "mf2_v": "as mf1_c"}
    p = dataclasses.replace(prior, **values)  # type: ignore[arg-type]
    return Estimate(p, values, ci, kept, float(sol.x[-1]), float(sol.cost), int(sol.nfev))
