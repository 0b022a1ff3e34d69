"""A Monte Carlo over plant tolerances (``twomass experiment montecarlo``).

N plants are drawn from ``--vary`` ranges, each parameter as a factor of the preset's
nominal value, uniform or log-uniform (``log:``), each plant with its own noise seed.
Every estimator keeps its nominal model. Per plant, the robustness sweep's runs and
figures (``experiment.point_of``, ``point_metrics``): eq. 12 of every estimator open loop
on ``testing`` and, with ``closed_loop``, ITAE, torsion RMS and stability of each fed
back on ``closed_loop``. One plant is one task (``plant_results``); its bags live in a
temporary folder of the worker, so a worker needs no file system shared with the caller.
"""

from __future__ import annotations

import json
import math
import re
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twomass_common.errors import ConfigError
from twomass_sim import experiment as ex

__all__ = ["MC_ESTIMATORS", "SUMMARY_KEYS", "Vary", "draw", "parse_vary", "plant_results",
           "summary", "write_metrics", "write_plots", "write_table"]

# The default set: one per family, quick enough for hundreds of plants.
MC_ESTIMATORS = ("kalman", "luenberger", "nn_ff_opt", "nn_ff_robust")
SUMMARY_KEYS = ("eq12_w2", "eq12_ms", "itae")
# Parameters a Monte Carlo may vary: the sweep's, less the whole-number ppr.
VARY_PARAMS = tuple(p for p in ex.ROBUST_PARAMS if p != "ppr")
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_SPEC = re.compile(rf"^(?P<param>[^=]+)=(?P<log>log:)?(?P<lo>{_NUM}):(?P<hi>{_NUM})$")


@dataclass(frozen=True)
class Vary:
    """One varied parameter: factors lo..hi of its nominal value, uniform or log-uniform."""

    param: str  # "plant.T2"
    lo: float
    hi: float
    log: bool

    def factor(self, u: float) -> float:
        """The factor at the uniform draw ``u`` in [0, 1)."""
        if self.log:
            return self.lo * math.exp(u * math.log(self.hi / self.lo))
        return self.lo + u * (self.hi - self.lo)


def parse_vary(text: str) -> tuple[Vary, ...]:
    """``plant.T2=0.5:2,plant.Tc=log:0.8:1.25`` -> the ranges; bad specs: one line."""
    expect = (f"expected a comma-separated list of plant.NAME=LO:HI or plant.NAME=log:LO:HI, "
              f"factors of the nominal value, NAME one of {', '.join(VARY_PARAMS)}")
    out: list[Vary] = []
    for item in (s.strip() for s in text.split(",")):
        m = _SPEC.match(item)
        if not m:
            raise ConfigError(f"--vary {text}: {item!r} is not a range ({expect})")
        param = m["param"].strip()
        section, _, name = param.partition(".")
        if section != "plant" or name not in VARY_PARAMS:
            raise ConfigError(f"--vary {text}: unknown parameter {param!r} ({expect})")
        lo, hi, log = float(m["lo"]), float(m["hi"]), bool(m["log"])
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
            raise ConfigError(f"--vary {item}: expected factors 0 <= LO <= HI")
        if log and lo <= 0:
            raise ConfigError(f"--vary {item}: a log-uniform range needs LO > 0")
        if any(v.param == param for v in out):
            raise ConfigError(f"--vary {text}: {param} is given twice")
        out.append(Vary(param, lo, hi, log))
    return tuple(out)


def draw(varies: Sequence[Vary], n: int, seed: int, *, plant: str) -> list[dict[str, Any]]:
    """The ``params`` of ``n`` plants: each varied parameter's value and the plant's seed.

    All draws are made here, by the caller, from one generator seeded ``seed``, so they
    do not depend on where the plants then run.
    """
    from twomass_plant.params import preset as plant_preset

    if isinstance(n, bool) or n < 1:
        raise ConfigError(f"--plants {n}: expected a whole number >= 1")
    if seed < 0:
        raise ConfigError(f"--seed {seed}: expected a whole number >= 0")
    nominal = plant_preset(plant)
    for v in varies:
        if getattr(nominal, v.param.partition(".")[2]) == 0:
            raise ConfigError(f"--vary {v.param}: its nominal value on preset {plant!r} is "
                              "0, so every factor of it is 0 (expected a parameter that is "
                              "not 0 on the preset, e.g. --plant rig)")
    rng = np.random.default_rng(seed)
    u = rng.random((n, len(varies)))
    seeds = rng.integers(0, 2**31 - 1, size=n)
    plants = []
    for i in range(n):
        params: dict[str, Any] = {
            v.param: getattr(nominal, v.param.partition(".")[2]) * v.factor(float(u[i, j]))
            for j, v in enumerate(varies)}
        params["plant.seed"] = int(seeds[i])
        plants.append(params)
    return plants


def plant_results(name: str, params: dict[str, Any], plant: str, estimators: Sequence[str],
                  closed_loop: bool, duration: float | None
                  ) -> dict[str, dict[str, float | bool | None]]:
    """One plant as one task: ``experiment.ROBUST_KEYS`` per estimator (itae, torsion_rms
    and stable None without ``closed_loop``)."""
    assign = [f"{k}={v!r}" for k, v in params.items()]
    with tempfile.TemporaryDirectory(prefix="twomass-mc-") as tmp:
        pt = ex.point_of(name, assign, Path(tmp), plant=plant, estimators=estimators,
                         duration=duration)
        ex.run_offline(pt.open_loop)
        if closed_loop:
            for r in pt.closed:
                ex.run_offline(r)
        res = ex.point_metrics(pt)
    if not closed_loop:
        for m in res.values():
            m.update(itae=None, torsion_rms=None, stable=None)
    return res


def _quantiles(values: Sequence[float | bool | None]) -> dict[str, float | None]:
    """p50, p95 and max; a missing figure (a run that diverged) counts as infinite, and
    a quantile that is infinite is None."""
    if all(v is None for v in values):
        return {"p50": None, "p95": None, "max": None}
    x = np.array([math.inf if v is None else float(v) for v in values])
    q = [*np.percentile(x, [50, 95]), x.max()]
    return {k: (float(v) if math.isfinite(v) else None)
            for k, v in zip(("p50", "p95", "max"), q, strict=True)}


def summary(plants: Sequence[dict[str, Any]], estimators: Sequence[str]
            ) -> dict[str, dict[str, Any]]:
    """Per estimator: the quantiles of SUMMARY_KEYS over the plants, and the stable share
    (None without closed-loop runs)."""
    out: dict[str, dict[str, Any]] = {}
    for e in estimators:
        rows = [p["results"][e] for p in plants]
        s: dict[str, Any] = {k: _quantiles([r[k] for r in rows]) for k in SUMMARY_KEYS}
        st = [r["stable"] for r in rows]
        s["stable_share"] = None if any(v is None for v in st) else sum(st) / len(st)
        out[e] = s
    return out


def write_metrics(out: Path, plants: Sequence[dict[str, Any]],
                  summ: dict[str, dict[str, Any]]) -> Path:
    """DIR/metrics.json: ``{"plants": [{"params", "results"}], "summary"}``, strict JSON."""
    p = out / "metrics.json"
    p.write_text(json.dumps({"plants": list(plants), "summary": summ}, indent=2,
                            allow_nan=False) + "\n")
    return p


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def write_table(out: Path, varies: Sequence[Vary], summ: dict[str, dict[str, Any]], *,
                n: int, seed: int, plant: str, closed_loop: bool) -> Path:
    """DIR/table.md: the ranges and, per estimator, the quantiles over the plants."""
    ranges = ", ".join(f"{v.param} x{v.lo:g}..x{v.hi:g}{' (log-uniform)' if v.log else ''}"
                       for v in varies)
    lines = ["# Monte Carlo: estimators with nominal models on drawn plants", "",
             f"{n} plants drawn from preset `{plant}` with seed {seed}: {ranges} (factors "
             "of the nominal value, uniform unless marked). eq. 12 (%) is of the open-loop "
             f"`{ex.OPEN_LOOP_SCENARIO}` run; ITAE [p.u. s^2] and the stable share of "
             f"`{ex.CLOSED_LOOP_SCENARIO}` with the estimator fed back"
             f"{'' if closed_loop else ' (not run: no --closed-loop)'}. A figure missing "
             "for a plant counts as infinite, shown as -.", "",
             "| estimator | eq. 12 w2 p50 / p95 / max | eq. 12 ms p50 / p95 / max "
             "| ITAE p50 / p95 / max | stable |", "|---|---|---|---|---|"]
    for e, s in summ.items():
        cells = [" / ".join(_fmt(s[k][q], ".3f" if k != "itae" else ".5f")
                            for q in ("p50", "p95", "max")) for k in SUMMARY_KEYS]
        share = s["stable_share"]
        lines.append(f"| {e} | " + " | ".join(cells)
                     + f" | {'-' if share is None else f'{100 * share:.1f} %'} |")
    lines.append("")
    p = out / "table.md"
    p.write_text("\n".join(lines))
    return p


def write_plots(out: Path, plants: Sequence[dict[str, Any]], estimators: Sequence[str]
                ) -> list[Path]:
    """``montecarlo_hist.png`` and ``montecarlo_cdf.png``: per figure of merit, one
    histogram or empirical CDF per estimator over the plants (finite values only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in SUMMARY_KEYS
            if any(p["results"][e][k] is not None for p in plants for e in estimators)]
    labels = {"eq12_w2": "eq. 12 w2 [%]", "eq12_ms": "eq. 12 ms [%]",
              "itae": "ITAE [p.u. s^2]"}
    paths = []
    for kind in ("hist", "cdf"):
        fig, axes = plt.subplots(1, max(len(keys), 1), figsize=(4.2 * max(len(keys), 1), 3.6),
                                 squeeze=False)
        for ax, k in zip(axes[0], keys, strict=False):
            for e in estimators:
                x = np.sort([float(p["results"][e][k]) for p in plants
                             if p["results"][e][k] is not None])
                if not len(x):
                    continue
                if kind == "hist":
                    ax.hist(x, bins=min(30, max(5, len(x) // 4)), histtype="step", label=e)
                    ax.set_ylabel("plants")
                else:
                    ax.step(x, np.arange(1, len(x) + 1) / len(plants), where="post",
                            label=e)
                    ax.set_ylabel("share of plants")
            ax.set_xlabel(labels[k])
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"Monte Carlo over {len(plants)} plants: "
                     f"{'histograms' if kind == 'hist' else 'empirical CDFs'}", fontsize=10)
        fig.subplots_adjust(left=0.07, right=0.98, bottom=0.16, top=0.88, wspace=0.28)
        p = out / f"montecarlo_{kind}.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths
