"""The closed-loop experiments of the paper's Figs. 8 and 10 (``twomass experiment``).

An experiment is a set of runs, one per scenario of the figure and per feedback source
(the plant's true w2 and ms, none, or an estimator), each on the figure's controller
design (w0, xi). Each run is written as a bag exactly as ``twomass simulate`` writes it;
the figures of merit (``twomass_sim.performance``) and eq. 12 of the fed-back estimate
are then computed from the bag, so a run made by the node graph instead is judged by
the same code from the same kind of file.

What runs a run is the caller's: ``run_offline`` here, or the launcher one layer up.

``robustness`` (``robustness_plan`` and below) sweeps one plant parameter at a time over
factors of its nominal value while every estimator keeps its nominal model: per point,
an open-loop ``testing`` run with true feedback (eq. 12 of every estimator) and one
``closed_loop`` run per estimator fed back (ITAE, torsion, stability).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twomass_bags.bagio import read_run, sample_table
from twomass_common.errors import ConfigError
from twomass_common.files import write_text, write_with
from twomass_common.scenarios import BUILTIN
from twomass_common.sources import FEEDBACK_BUILTIN
from twomass_estimators import registry
from twomass_estimators.evaluation.metrics import eq12
from twomass_sim import simulate
from twomass_sim.performance import performance
from twomass_sim.runconfig import RunConfig, resolve

__all__ = ["FIGURES", "METRIC_KEYS", "ROBUST_ESTIMATORS", "ROBUST_FACTORS", "ROBUST_KEYS",
           "ROBUST_PARAMS", "SOURCES", "STABLE_SPEED_ERROR", "STABLE_TORSION_STD",
           "STABLE_WINDOW_S", "Figure", "PlannedRun", "Point", "check_out", "measured_run",
           "metrics_of", "plan", "point_metrics", "point_of", "robustness_plan",
           "run_offline", "stable",
           "write_metrics", "write_plots", "write_robustness_metrics",
           "write_robustness_plots", "write_robustness_table", "write_table"]


def _png(fig: Any, p: Path) -> None:
    """Save a figure whole or not at all (docs/files.md)."""
    write_with(p, lambda fh: fig.savefig(fh, format="png", dpi=100), "figure", force=True)

# Feedback sources every experiment compares, in the order of the table and the plots.
SOURCES = ("true", "none", "nn_ff", "nn_cf", "nn_ff_opt", "kalman", "luenberger")
METRIC_KEYS = ("itae", "overshoot_percent", "settling_time_s", "torsion_rms", "eq12_w2",
               "eq12_ms")


@dataclass(frozen=True)
class Figure:
    """One of the paper's closed-loop figures: its scenarios and controller design."""

    name: str
    scenarios: tuple[str, ...]
    w0: float  # 1/s, eqs. 5-8
    xi: float
    paper: str  # what the paper states for the figure, in our words


FIGURES: dict[str, Figure] = {
    "fig8": Figure(
        "fig8", ("closed_loop",), 40.0, 0.7,
        "The paper, Fig. 8, is a simulation of the closed-loop structure of its Fig. 2 "
        "with the load speed w2 and the shaft torque ms fed back from the neural "
        "estimators, designed for w0 = 40 1/s and xi = 0.7, while the drive reverses and "
        "a load torque is applied. It states that the motor and load speeds have the "
        "desired shapes, that the estimation errors of w2 and ms are very small, and "
        "that the real and estimated transients are almost identical. It gives no "
        "figures of merit for the speed response."),
    "fig10": Figure(
        "fig10", ("rig_02", "rig_04"), 45.0, 1.0,
        "The paper, Fig. 10, is measured on the laboratory rig (no shaft-torque sensor: "
        "its ms is checked against a Kalman filter) with the neural estimates fed back, "
        "designed for w0 = 45 1/s and xi = 1. The drive reverses at 0.2 of the nominal "
        "speed (kept low so the torque limit is not reached) and at 0.4; a passive load "
        "torque of 0.8 is applied at t = 1.5 s. It states that only a small, quickly "
        "damped error of the estimated w2 appears when the load is applied, that ms is "
        "estimated very accurately, that the structure works at 0.4 as well, and that "
        "the torsional vibrations are suppressed effectively. It gives no figures of "
        "merit for the speed response."),
}


@dataclass(frozen=True)
class PlannedRun:
    """One run of an experiment: what it is called, what it runs, where its bag goes."""

    key: str  # "SOURCE" (one scenario) or "SCENARIO/SOURCE"
    scenario: str  # built-in scenario name
    source: str  # feedback source
    cfg: RunConfig
    bag: Path

    @property
    def shortened(self) -> bool:
        """Whether the run is shorter than its built-in scenario (``--duration``)."""
        return self.cfg.scenario.duration != BUILTIN[self.scenario]().duration


def check_out(out: Path) -> None:
    """Refuse an output folder that exists and is not empty (nothing is overwritten)."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"output folder '{out}' exists and is not empty (expected a new "
                          "or empty folder)")


def _check_names(option: str, what: str, names: Sequence[str], known: Sequence[str]) -> None:
    """Refuse an empty list, an unknown name or a name given twice (one line)."""
    bad = [s for s in names if s not in known]
    if bad or not names:
        raise ConfigError(f"{option} {','.join(names)}: unknown {what} "
                          f"{bad[0] if bad else '(none given)'!r} (expected a comma-separated "
                          f"list of: {', '.join(known)})")
    if len(set(names)) != len(names):
        raise ConfigError(f"{option} {','.join(names)}: a {what} is named twice")


def _check_duration(duration: float | None) -> None:
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration {duration}: expected a number of seconds > 0")


def _shortened(cfg: RunConfig, duration: float | None) -> RunConfig:
    """``cfg`` with its scenario cut to ``duration`` s where that is shorter."""
    if duration is not None and duration < cfg.scenario.duration:
        cfg = dataclasses.replace(
            cfg, scenario=dataclasses.replace(cfg.scenario, duration=duration))
    return cfg


def plan(figure: str, out: str | Path, *, plant: str = "rig",
         sources: Sequence[str] = SOURCES, duration: float | None = None) -> list[PlannedRun]:
    """The runs of ``figure`` on preset ``plant``; ``duration`` [s] cuts every run short."""
    if figure not in FIGURES:
        raise ConfigError(f"unknown experiment {figure!r} (expected one of: "
                          f"{', '.join(FIGURES)})")
    fig = FIGURES[figure]
    _check_names("--sources", "source", sources, (*FEEDBACK_BUILTIN, *registry.available()))
    _check_duration(duration)
    root = Path(out) / "bags"
    runs = []
    for scen in fig.scenarios:
        for src in sources:
            cfg = _shortened(resolve(scenario=scen, plant=plant, feedback=src, assignments=[
                f"controller.w0={fig.w0}", f"controller.xi={fig.xi}"]), duration)
            one = len(fig.scenarios) == 1
            key = src if one else f"{scen}/{src}"
            runs.append(PlannedRun(key, scen, src, cfg, root / key))
    return runs


def run_offline(run: PlannedRun) -> str:
    """Simulate one run without ROS and write its bag as ``twomass simulate`` does.

    Returns "" or why the run stopped early (its samples before that are in the bag).
    """
    run.bag.parent.mkdir(parents=True, exist_ok=True)
    summary = simulate.run(run.cfg)
    simulate.write_run(run.bag, run.cfg, summary.result)
    return summary.result.error


def measured_run(run: PlannedRun) -> tuple[str, dict[str, float | None] | None,
                                           dict[str, Any] | None]:
    """One offline run as one task: why it stopped ("" if not), its metrics and sample
    table (None where it wrote no bag)."""
    why = run_offline(run)
    if not run.bag.exists():
        return why, None, None
    m, table = metrics_of(run)
    return why, m, table


def _finite(x: float) -> float | None:
    """``x``, or None (JSON null) where it is NaN or infinite."""
    return float(x) if math.isfinite(x) else None


def _load_changes(cfg: RunConfig) -> np.ndarray:
    """Sample indices at which the scenario's load torque changes (they end a step)."""
    _, mLa, mLp = cfg.scenario.samples(cfg.plant.Ts)
    return np.flatnonzero(np.diff(mLa + mLp) != 0) + 1


def metrics_of(run: PlannedRun) -> tuple[dict[str, float | None], dict[str, Any]]:
    """The figures of merit of a recorded run and its sample table (for the plots).

    eq12_w2 and eq12_ms are eq. 12 of the fed-back estimator's estimate against the true
    w2 and ms over the run, in %; None for the true and no feedback. A figure that is
    undefined (no reference step, w2 not settled before the next event) is None.
    """
    table = sample_table(read_run(run.bag))
    Ts = run.cfg.plant.Ts
    perf = performance(table["w_ref"], table["w2"], table["ms"], Ts, _load_changes(run.cfg))
    out: dict[str, float | None] = {k: _finite(v) for k, v in perf.items()}
    for sig in ("w2", "ms"):
        col = f"{run.source}.{sig}"
        out[f"eq12_{sig}"] = (_finite(eq12(table[sig], table[col])["eq12_percent"])
                              if col in table else None)
    return {k: out[k] for k in METRIC_KEYS}, table


def write_metrics(out: Path, metrics: dict[str, dict[str, float | None]]) -> Path:
    """DIR/metrics.json: ``{"runs": {KEY: {metric: value}}}``, strict JSON."""
    p = out / "metrics.json"
    write_text(p, json.dumps({"runs": metrics}, indent=2, allow_nan=False) + "\n",
               "experiment file", force=True)
    return p


def _fmt(x: float | None, spec: str, none: str) -> str:
    return none if x is None else format(x, spec)


def write_table(out: Path, figure: str, metrics: dict[str, dict[str, float | None]],
                *, plant: str, graph: str | None) -> Path:
    """DIR/table.md: the metrics of every run and what the paper states for the figure."""
    fig = FIGURES[figure]
    how = f"the node graph `{graph}` (lockstep)" if graph else "the offline simulator"
    lines = [f"# {figure}: closed loop with fed-back estimates",
             "",
             f"Preset `{plant}`, controller w0 = {fig.w0:g} 1/s, xi = {fig.xi:g}, runs by "
             f"{how}. Definitions in docs/experiments.md; settling time and overshoot are "
             "the worst over the reference steps; eq. 12 is of the fed-back estimate.",
             "",
             "| run | ITAE [p.u. s^2] | overshoot [%] | settling [s] | torsion RMS [p.u.] "
             "| eq. 12 w2 [%] | eq. 12 ms [%] |",
             "|---|---|---|---|---|---|---|"]
    for key, m in metrics.items():
        lines.append(
            f"| {key} | {_fmt(m['itae'], '.5f', '-')} "
            f"| {_fmt(m['overshoot_percent'], '.1f', '-')} "
            f"| {_fmt(m['settling_time_s'], '.3f', 'not settled')} "
            f"| {_fmt(m['torsion_rms'], '.5f', '-')} "
            f"| {_fmt(m['eq12_w2'], '.3f', '-')} | {_fmt(m['eq12_ms'], '.3f', '-')} |")
    lines += ["", "## What the paper states", "", fig.paper, ""]
    p = out / "table.md"
    write_text(p, "\n".join(lines), "experiment file", force=True)
    return p


def write_plots(out: Path, figure: str, runs: Sequence[PlannedRun],
                tables: dict[str, dict[str, Any]]) -> list[Path]:
    """PNGs in the manner of the paper's Figs. 8 and 10, one pair per scenario.

    ``FIG_SCENARIO.png``: w_ref with w2 of every source, ms, me and mL of every source;
    ``FIG_SCENARIO_sources.png``: one row per source with w_ref, w1, w2 (and the fed-back
    estimate of w2) and ms (and its estimate).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    for scen in dict.fromkeys(r.scenario for r in runs):
        mine = [r for r in runs if r.scenario == scen and r.key in tables]
        if not mine:
            continue
        fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
        first = tables[mine[0].key]
        ax[0].plot(first["t"], first["w_ref"], "k--", lw=1.0, label="w_ref")
        for r in mine:
            tb = tables[r.key]
            ax[0].plot(tb["t"], tb["w2"], lw=0.9, label=f"w2, {r.source}")
            ax[1].plot(tb["t"], tb["ms"], lw=0.8, label=r.source)
            ax[2].plot(tb["t"], tb["me"], lw=0.8, label=r.source)
            ax[3].plot(tb["t"], tb["mL"], lw=0.8, label=r.source)
        for a, what in zip(ax, ("w_ref, w2 [p.u.]", "ms [p.u.]", "me [p.u.]", "mL [p.u.]"),
                           strict=True):
            a.set_ylabel(what)
            a.grid(alpha=0.3)
        ax[0].legend(loc="upper right", fontsize=7, ncol=2)
        ax[1].legend(loc="upper right", fontsize=7, ncol=2)
        ax[-1].set_xlabel("t [s]")
        ax[0].set_title(f"{figure}, {scen}: load speed, shaft, motor and load torque by "
                        "feedback source", fontsize=10)
        # Fixed margins: tight_layout costs seconds per figure and gains nothing here.
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.05, top=0.96, hspace=0.12)
        p = out / f"{figure}_{scen}.png"
        _png(fig, p)
        plt.close(fig)
        paths.append(p)

        fig, ax = plt.subplots(len(mine), 2, figsize=(11, 1.9 * len(mine) + 0.8),
                               sharex=True, squeeze=False)
        for i, r in enumerate(mine):
            tb = tables[r.key]
            a, b = ax[i]
            a.plot(tb["t"], tb["w_ref"], "k--", lw=0.8, label="w_ref")
            a.plot(tb["t"], tb["w1"], "b", lw=0.7, label="w1")
            a.plot(tb["t"], tb["w2"], "g", lw=0.9, label="w2")
            b.plot(tb["t"], tb["ms"], "g", lw=0.9, label="ms")
            if f"{r.source}.w2" in tb:
                a.plot(tb["t"], tb[f"{r.source}.w2"], "r:", lw=0.9, label="w2 estimated")
                b.plot(tb["t"], tb[f"{r.source}.ms"], "r:", lw=0.9, label="ms estimated")
            a.set_ylabel(f"{r.source}\n[p.u.]", fontsize=8)
            for c in (a, b):
                c.grid(alpha=0.3)
                c.legend(loc="upper right", fontsize=6)
        ax[0, 0].set_title(f"{figure}, {scen}: speeds", fontsize=10)
        ax[0, 1].set_title(f"{figure}, {scen}: shaft torque", fontsize=10)
        ax[-1, 0].set_xlabel("t [s]")
        ax[-1, 1].set_xlabel("t [s]")
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.8 / fig.get_figheight(),
                            top=1 - 0.45 / fig.get_figheight(), hspace=0.15, wspace=0.18)
        p = out / f"{figure}_{scen}_sources.png"
        _png(fig, p)
        plt.close(fig)
        paths.append(p)
    return paths


# --- robustness: the plant changes under estimators that keep their nominal models ---

ROBUST_ESTIMATORS = ("kalman", "kalman_adaptive", "luenberger", "nn_ff", "nn_cf",
                     "nn_ff_opt", "nn_ff_robust", "nn_cf_robust", "nn_plus")
ROBUST_FACTORS = (0.5, 0.75, 1.0, 1.5, 2.0)
# Plant parameters a sweep may scale (twomass_plant.params.PlantParams).
ROBUST_PARAMS = ("T1", "T2", "Tc", "eps", "mf1_c", "mf1_v", "mf2_c", "mf2_v", "Tm", "ppr",
                 "me_noise")
ROBUST_KEYS = ("eq12_w2", "eq12_ms", "itae", "torsion_rms", "stable")
OPEN_LOOP_SCENARIO = "testing"
CLOSED_LOOP_SCENARIO = "closed_loop"
# Stability of a closed-loop run (``stable``): it ran every sample with finite signals,
# and over its last STABLE_WINDOW_S the load speed is within STABLE_SPEED_ERROR of the
# reference and the shaft torque's standard deviation is below STABLE_TORSION_STD.
STABLE_WINDOW_S = 0.5  # s
STABLE_SPEED_ERROR = 0.02  # p.u., max |w_ref - w2| (4 % of the scenario's 0.5 p.u.)
STABLE_TORSION_STD = 0.01  # p.u., std of ms (a settled run: about 3e-4)


@dataclass(frozen=True)
class Point:
    """One point of a sweep: a plant parameter at a factor of its nominal value."""

    key: str  # "plant.T2=0.5"
    param: str  # "plant.T2"
    factor: float
    value: float  # the parameter's value at this point (an int for ppr)
    open_loop: PlannedRun  # testing, true feedback, every estimator alongside
    closed: tuple[PlannedRun, ...]  # closed_loop, one per estimator fed back


def _point_value(param: str, nominal: float, factor: float, plant: str) -> float:
    """The value of ``param`` at ``factor``; refuses what cannot be a sweep point."""
    if isinstance(nominal, bool) or nominal == 0:
        raise ConfigError(f"--param {param}: its nominal value on preset {plant!r} is 0, so "
                          "every factor of it is 0 (expected a parameter that is not 0 on "
                          "the preset, e.g. --plant rig)")
    if isinstance(nominal, int):
        value = int(round(nominal * factor))
        if value < 1:
            raise ConfigError(f"--factors {factor:g}: {param} = {nominal} x {factor:g} "
                              f"rounds to {value} (expected a factor that leaves at least 1)")
        return value
    return nominal * factor


def robustness_plan(out: str | Path, *, params: Sequence[str] = ("plant.T2",),
                    factors: Sequence[float] = ROBUST_FACTORS, plant: str = "rig",
                    estimators: Sequence[str] = ROBUST_ESTIMATORS,
                    duration: float | None = None) -> list[Point]:
    """The points of a sweep, each parameter in turn over ``factors`` of its nominal value.

    Every estimator is made for the preset ``plant`` as it is (its nominal models and
    settings), whatever the point's plant; ``duration`` [s] cuts every run short.
    """
    from twomass_plant.params import preset as plant_preset

    _check_names("--estimators", "estimator", estimators, registry.available())
    _check_duration(duration)
    if not factors:
        raise ConfigError("--factors: none given (expected a comma-separated list of "
                          "numbers > 0, e.g. 0.5,1,2)")
    for f in factors:
        if not (math.isfinite(f) and f > 0):
            raise ConfigError(f"--factors {','.join(f'{x:g}' for x in factors)}: {f:g} is "
                              "not a number > 0 (expected factors of the nominal value)")
    if len({f'{f:g}' for f in factors}) != len(factors):
        raise ConfigError(f"--factors {','.join(f'{x:g}' for x in factors)}: a factor is "
                          "given twice")
    if not params or len(set(params)) != len(params):
        raise ConfigError(f"--param {','.join(params) or '(none)'}: expected each of "
                          "plant.NAME once")
    nominal = plant_preset(plant)
    root = Path(out) / "bags"
    points = []
    for param in params:
        section, _, name = param.partition(".")
        if section != "plant" or name not in ROBUST_PARAMS:
            raise ConfigError(f"--param {param!r}: expected plant.NAME with NAME one of "
                              f"{', '.join(ROBUST_PARAMS)}")
        for f in factors:
            value = _point_value(param, getattr(nominal, name), f, plant)
            key = f"{param}={f:g}"
            points.append(point_of(key, [f"{param}={value!r}"], root / key, plant=plant,
                                   estimators=estimators, duration=duration, param=param,
                                   factor=f, value=value))
    return points


def point_of(key: str, assignments: Sequence[str], folder: Path, *, plant: str,
             estimators: Sequence[str], duration: float | None, param: str = "",
             factor: float = 1.0, value: float = math.nan) -> Point:
    """The runs of one changed plant (``--set`` lines ``assignments`` on preset ``plant``),
    their bags under ``folder``: open loop with every estimator, closed loop with each."""
    assign = list(assignments)
    ol_cfg = _shortened(resolve(scenario=OPEN_LOOP_SCENARIO, plant=plant, feedback="true",
                                estimators=tuple(estimators), assignments=assign), duration)
    ol = PlannedRun(f"{key}/open_loop", OPEN_LOOP_SCENARIO, "true", ol_cfg,
                    folder / "open_loop")
    closed = tuple(
        PlannedRun(f"{key}/{est}", CLOSED_LOOP_SCENARIO, est,
                   _shortened(resolve(scenario=CLOSED_LOOP_SCENARIO, plant=plant,
                                      feedback=est, assignments=assign), duration),
                   folder / est)
        for est in estimators)
    return Point(key, param, factor, value, ol, closed)


def stable(run: PlannedRun, table: dict[str, Any]) -> bool:
    """Whether a recorded closed-loop run is stable (the criterion above the constants)."""
    n = run.cfg.scenario.n_samples(run.cfg.plant.Ts)
    cols = ["w_ref", "w1", "w2", "ms", "me", f"{run.source}.w2", f"{run.source}.ms"]
    if len(table["t"]) != n or any(not np.all(np.isfinite(table[c])) for c in cols
                                   if c in table):
        return False
    tail = max(int(round(STABLE_WINDOW_S / run.cfg.plant.Ts)), 1)
    err = np.abs(np.asarray(table["w_ref"][-tail:]) - np.asarray(table["w2"][-tail:]))
    return bool(err.max() <= STABLE_SPEED_ERROR
                and float(np.std(table["ms"][-tail:])) <= STABLE_TORSION_STD)


def point_metrics(point: Point) -> dict[str, dict[str, float | bool | None]]:
    """ROBUST_KEYS per estimator of one point, from its recorded bags.

    eq12_w2 and eq12_ms are of the open-loop run (true feedback); itae and torsion_rms
    of the closed loop with that estimator fed back; None where a run or a figure is
    missing or not finite, and stable False where the closed-loop run is missing.
    """
    ol = (sample_table(read_run(point.open_loop.bag)) if point.open_loop.bag.exists()
          else None)
    out: dict[str, dict[str, float | bool | None]] = {}
    for run in point.closed:
        m: dict[str, float | bool | None] = {}
        for sig in ("w2", "ms"):
            col = f"{run.source}.{sig}"
            m[f"eq12_{sig}"] = (_finite(eq12(ol[sig], ol[col])["eq12_percent"])
                                if ol is not None and col in ol else None)
        if run.bag.exists():
            perf, table = metrics_of(run)
            m["itae"], m["torsion_rms"] = perf["itae"], perf["torsion_rms"]
            m["stable"] = stable(run, table)
        else:
            m.update(itae=None, torsion_rms=None, stable=False)
        out[run.source] = {k: m[k] for k in ROBUST_KEYS}
    return out


def write_robustness_metrics(out: Path,
                             points: dict[str, dict[str, dict[str, float | bool | None]]]
                             ) -> Path:
    """DIR/metrics.json: ``{"points": {POINT: {ESTIMATOR: {metric: value}}}}``, strict JSON."""
    p = out / "metrics.json"
    write_text(p, json.dumps({"points": points}, indent=2, allow_nan=False) + "\n",
               "experiment file", force=True)
    return p


def _by_param(points: Sequence[Point]) -> dict[str, list[Point]]:
    out: dict[str, list[Point]] = {}
    for pt in points:
        out.setdefault(pt.param, []).append(pt)
    return out


def write_robustness_table(out: Path, points: Sequence[Point],
                           metrics: dict[str, dict[str, dict[str, float | bool | None]]],
                           *, plant: str) -> Path:
    """DIR/table.md: per swept parameter, eq. 12 and the closed-loop figures per factor."""
    lines = ["# Robustness: estimators with nominal models on a changed plant", "",
             f"Preset `{plant}`; each parameter is scaled by the factor on its nominal "
             "value while every estimator keeps its nominal model. eq. 12 (w2 / ms, %) is "
             f"of the open-loop `{OPEN_LOOP_SCENARIO}` run with true feedback; ITAE "
             f"[p.u. s^2] and torsion RMS [p.u.] of `{CLOSED_LOOP_SCENARIO}` with the "
             "estimator fed back; `unstable` marks a run that failed the criterion of "
             "docs/robustness.md. `worst/x1` is the worst eq. 12 over the factors divided "
             "by the one at factor 1.", ""]
    for param, pts in _by_param(points).items():
        ests = list(dict.fromkeys(r.source for pt in pts for r in pt.closed))
        head = " | ".join(f"x{pt.factor:g}" for pt in pts)
        nom = next((pt for pt in pts if pt.factor == 1.0), None)
        lines += [f"## {param} (nominal {pts[0].value / pts[0].factor:g})", "",
                  "eq. 12 w2 / ms [%]:", "",
                  f"| estimator | {head} |" + (" worst/x1 w2 | worst/x1 ms |" if nom else ""),
                  "|---|" + "---|" * (len(pts) + (2 if nom else 0))]
        for e in ests:
            cells = [f"{_fmt(metrics[pt.key][e]['eq12_w2'], '.3f', '-')} / "  # type: ignore[arg-type]
                     f"{_fmt(metrics[pt.key][e]['eq12_ms'], '.3f', '-')}"  # type: ignore[arg-type]
                     for pt in pts]
            if nom:
                for sig in ("w2", "ms"):
                    vals = [metrics[pt.key][e][f"eq12_{sig}"] for pt in pts]
                    base = metrics[nom.key][e][f"eq12_{sig}"]
                    ok = [v for v in vals if isinstance(v, float)]
                    cells.append("-" if not ok or len(ok) < len(vals) or not base
                                 else f"{max(ok) / float(base):.2f}")
            lines.append(f"| {e} | " + " | ".join(cells) + " |")
        lines += ["", "closed loop: ITAE / torsion RMS:", "", f"| estimator | {head} |",
                  "|---|" + "---|" * len(pts)]
        for e in ests:
            cells = []
            for pt in pts:
                m = metrics[pt.key][e]
                cell = (f"{_fmt(m['itae'], '.5f', '-')} / "  # type: ignore[arg-type]
                        f"{_fmt(m['torsion_rms'], '.5f', '-')}")  # type: ignore[arg-type]
                cells.append(cell if m["stable"] else f"{cell} unstable")
            lines.append(f"| {e} | " + " | ".join(cells) + " |")
        lines.append("")
    p = out / "table.md"
    write_text(p, "\n".join(lines), "experiment file", force=True)
    return p


def write_robustness_plots(out: Path, points: Sequence[Point],
                           metrics: dict[str, dict[str, dict[str, float | bool | None]]]
                           ) -> list[Path]:
    """``robustness_SECTION_NAME.png`` per swept parameter: four panels against the factor.

    eq. 12 of w2 and of ms (open loop), ITAE and torsion RMS (closed loop), one line per
    estimator; an unstable closed-loop point is drawn as a red cross.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    panels = (("eq12_w2", "eq. 12 w2 [%] (open loop)"), ("eq12_ms", "eq. 12 ms [%] (open loop)"),
              ("itae", "ITAE [p.u. s^2] (closed loop)"),
              ("torsion_rms", "torsion RMS [p.u.] (closed loop)"))
    for param, pts in _by_param(points).items():
        ests = list(dict.fromkeys(r.source for pt in pts for r in pt.closed))
        fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
        x = np.array([pt.factor for pt in pts])
        for ax, (key, label) in zip(axes.ravel(), panels, strict=True):
            for e in ests:
                y = np.array([np.nan if metrics[pt.key][e][key] is None
                              else float(metrics[pt.key][e][key])  # type: ignore[arg-type]
                              for pt in pts])
                ax.plot(x, y, "o-", lw=1.0, ms=3, label=e)
                bad = np.array([not metrics[pt.key][e]["stable"] for pt in pts])
                if key in ("itae", "torsion_rms") and bad.any():
                    ax.plot(x[bad], y[bad], "rx", ms=9)
            ax.set_xscale("log")
            ax.set_xticks(x)
            ax.set_xticklabels([f"{f:g}" for f in x])
            ax.minorticks_off()
            ax.set_ylabel(label, fontsize=9)
            ax.grid(alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel(f"{param} / nominal")
        axes[0, 0].legend(fontsize=7, ncol=2)
        fig.suptitle(f"Estimators with nominal models while {param} changes", fontsize=11)
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.07, top=0.93, hspace=0.12,
                            wspace=0.22)
        p = out / f"robustness_{param.replace('.', '_')}.png"
        _png(fig, p)
        plt.close(fig)
        paths.append(p)
    return paths
