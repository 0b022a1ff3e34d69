"""``identify``: a record in, an identified plant, its intervals and its fit out."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twomass_plant.params import PlantParams
from twomass_sim.identify import fit, freq, model
from twomass_sim.identify.data import IdentData, require_excitation
from twomass_sim.identify.firstguess import equation_error

__all__ = ["HOLD_OUT", "Identification", "estimate_Tm", "identify"]

HOLD_OUT = 0.3  # share of the record kept for validation when no other record is given
REPORTED = ("T1", "T2", "Tc", "eps", "mf1_c", "mf1_v", "mf2_c", "mf2_v", "Tm")


@dataclass
class Identification:
    """What ``twomass identify`` prints and writes."""

    plant: PlantParams
    values: dict[str, float]
    ci95: dict[str, float]
    kept: dict[str, str]
    fits: dict[str, float]  # NRMSE fit % on the validation record
    validation: str
    resonance_hz: float
    antiresonance_hz: float
    measured_hz: dict[str, float]
    seconds: float
    frf: dict[str, Any] = field(default_factory=dict)
    val_t: np.ndarray = field(default_factory=lambda: np.empty(0))
    val_meas: dict[str, np.ndarray] = field(default_factory=dict)
    val_sim: dict[str, np.ndarray] = field(default_factory=dict)

    def plant_section(self) -> dict[str, float]:
        """The ``plant:`` values that ``--params`` reads: what was estimated, and Ts."""
        out = {k: float(getattr(self.plant, k)) for k in REPORTED
               if k in self.values or k in ("T1", "T2", "Tc")}
        out["Ts"] = float(self.plant.Ts)
        return out

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` document."""
        def fin(v: float) -> float | None:
            return None if not math.isfinite(v) else v
        return {"parameters": {k: {"value": self.values[k], "ci95": fin(self.ci95.get(
                    k, math.nan))} for k in REPORTED if k in self.values},
                "kept": self.kept, "fit_percent": {k: fin(v) for k, v in self.fits.items()},
                "validation": self.validation,
                "resonance_hz": self.resonance_hz, "antiresonance_hz": self.antiresonance_hz,
                "resonance_rad_s": self.resonance_hz * 2 * math.pi,
                "antiresonance_rad_s": self.antiresonance_hz * 2 * math.pi,
                "measured_hz": {k: fin(v) for k, v in self.measured_hz.items()},
                "seconds": self.seconds, "plant": self.plant_section()}


def estimate_Tm(me_ref: np.ndarray, me: np.ndarray, Ts: float) -> tuple[float, float]:
    """Torque-loop time constant from me[k+1] - r[k] = a (me[k] - r[k]), a = exp(-Ts/Tm).

    Linear least squares for a; returns Tm and its 95 % half-width. A converter's dead
    time is lumped into this first-order lag.
    """
    x = me[:-1] - me_ref[:-1]
    y = me[1:] - me_ref[:-1]
    a = float(x @ y / (x @ x))
    res = y - a * x
    sa = math.sqrt(float(res @ res) / max(x.size - 1, 1) / float(x @ x))
    a = min(max(a, 1e-12), 1 - 1e-12)
    Tm = -Ts / math.log(a)
    # dTm/da = Ts / (a ln(a)^2)
    return Tm, 1.96 * sa * Ts / (a * math.log(a) ** 2)


def identify(d: IdentData, prior: PlantParams, *, validate: IdentData | None = None
             ) -> Identification:
    """Identify the plant of record ``d``; validate on ``validate`` or on its held-out tail."""
    t0 = time.perf_counter()
    require_excitation(d, "bag")
    if validate is None:
        cut = int(round(d.n * (1 - HOLD_OUT)))
        train, val = d.part(0, cut), d.part(cut, d.n)
        where = f"the last {HOLD_OUT:.0%} of {d.path} (not used for the estimates)"
    else:
        train, val = d, validate
        where = validate.path
    prior = dataclasses.replace(prior, Ts=d.Ts)
    if train.w2 is not None:
        g = equation_error(train, prior.w_stick)
        m0 = g.pop("mSD_0")
        start = dataclasses.replace(prior, **{k: max(v, fit.LOWER.get(k, 0.0))  # type: ignore[arg-type]
                                              for k, v in g.items()})
    else:
        start, m0 = _motor_side_start(train, prior), 0.0
    est = fit.output_error(train, start, prior, mSD_0=m0, max_nfev=15)
    values, ci = dict(est.values), dict(est.ci95)
    kept = dict(est.kept)
    plant = est.params
    if d.me_ref is not None:
        Tm, hw = estimate_Tm(d.me_ref, d.me, d.Ts)
        values["Tm"], ci["Tm"] = Tm, hw
        plant = dataclasses.replace(plant, Tm=Tm)
    else:
        kept["Tm"] = "no me_ref in the record: the torque loop is not seen"
    # Validation: the model simulated over the validation record from its first speeds,
    # the initial shaft torque estimated as compare does.
    mp = model.with_values(plant, {})
    m0v = fit.best_initial(mp, val)
    y = fit.simulate_fit(mp, val, m0v)
    fits = {"w1": fit.fit_percent(val.w1, y[:, 0])}
    meas = {"w1": val.w1}
    sim = {"w1": y[:, 0]}
    if val.w2 is not None:
        fits["w2"] = fit.fit_percent(val.w2, y[:, 1])
        meas["w2"], sim["w2"] = val.w2, y[:, 1]
    # Frequency responses over the whole record.
    seg = min(4.0, d.n * d.Ts / 2.5)  # s per Welch segment: resolution against averaging
    f, H1, _ = freq.measured_response(d.me, d.w1, d.Ts, seg)
    H2 = freq.measured_response(d.me, d.w2, d.Ts, seg)[1] if d.w2 is not None else None
    f_max = min(5.0 * plant.resonance / (2 * math.pi), 0.5 / d.Ts)
    f_model = np.logspace(np.log10(max(f[1], 0.1)), np.log10(f_max), 800)
    M1, M2 = freq.model_response(plant, f_model)
    f_res = plant.resonance / (2 * math.pi)
    f_anti = plant.antiresonance / (2 * math.pi)
    band = (0.3 * f_anti, min(3.0 * f_res, 0.45 / d.Ts))
    fa, fr = freq.peaks(f, H1, band)
    frf = {"f": f, "f_model": f_model, "meas_w1": H1, "model_w1": M1, "meas_w2": H2,
           "model_w2": M2 if H2 is not None else None, "f_res": f_res, "f_anti": f_anti,
           "f_max": f_max}
    return Identification(plant, values, ci, kept, fits, where, f_res, f_anti,
                          {"resonance": fr, "antiresonance": fa},
                          time.perf_counter() - t0, frf, np.arange(val.n) * val.Ts, meas, sim)


def _motor_side_start(d: IdentData, prior: PlantParams) -> PlantParams:
    """Start of a w1-only fit: T1 + T2 and the resonances from me -> w1."""
    f, H1, _ = freq.measured_response(d.me, d.w1, d.Ts)
    band = (0.5, 0.45 / d.Ts)
    fa, fr = freq.peaks(f, H1, band)
    # Low frequencies: |H1| = 1 / ((T1 + T2) w).
    lowf = (f > 0.3) & (f < 0.5 * fa) if math.isfinite(fa) else (f > 0.3) & (f < 2.0)
    T = float(np.median(1.0 / (np.abs(H1[lowf]) * 2 * np.pi * f[lowf]))) if lowf.any() \
        else prior.T1 + prior.T2
    if not (math.isfinite(fa) and math.isfinite(fr) and fr > fa > 0):
        share = prior.T1 / (prior.T1 + prior.T2)
        return dataclasses.replace(prior, T1=T * share, T2=T * (1 - share))
    wa, wr = 2 * math.pi * fa, 2 * math.pi * fr
    # wr^2 / wa^2 = (T1 + T2) / T1 and wa^2 = 1 / (T2 Tc)
    T1 = T * wa**2 / wr**2
    T2 = max(T - T1, 1e-3)
    return dataclasses.replace(prior, T1=T1, T2=T2, Tc=1.0 / (wa**2 * T2))
