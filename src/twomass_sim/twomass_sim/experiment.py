"""The closed-loop experiments of the paper's Figs. 8 and 10 (``twomass experiment``).

An experiment is a set of runs, one per scenario of the figure and per feedback source
(the plant's true w2 and ms, none, or an estimator), each on the figure's controller
design (w0, xi). Each run is written as a bag exactly as ``twomass simulate`` writes it;
the figures of merit (``twomass_sim.performance``) and eq. 12 of the fed-back estimate
are then computed from the bag, so a run made by the node graph instead is judged by
the same code from the same kind of file.

What runs a run is the caller's: ``run_offline`` here, or the launcher one layer up.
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
from twomass_common.scenarios import BUILTIN
from twomass_estimators import registry
from twomass_estimators.evaluation.metrics import eq12
from twomass_sim import simulate
from twomass_sim.performance import performance
from twomass_sim.runconfig import FEEDBACK_BUILTIN, RunConfig, resolve

__all__ = ["FIGURES", "METRIC_KEYS", "SOURCES", "Figure", "PlannedRun", "check_out",
           "metrics_of", "plan", "run_offline", "write_metrics", "write_plots",
           "write_table"]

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


def plan(figure: str, out: str | Path, *, plant: str = "rig",
         sources: Sequence[str] = SOURCES, duration: float | None = None) -> list[PlannedRun]:
    """The runs of ``figure`` on preset ``plant``; ``duration`` [s] cuts every run short."""
    if figure not in FIGURES:
        raise ConfigError(f"unknown experiment {figure!r} (expected one of: "
                          f"{', '.join(FIGURES)})")
    fig = FIGURES[figure]
    known = (*FEEDBACK_BUILTIN, *registry.available())
    bad = [s for s in sources if s not in known]
    if bad or not sources:
        raise ConfigError(f"--sources {','.join(sources)}: unknown source "
                          f"{bad[0] if bad else '(none given)'!r} (expected a comma-separated "
                          f"list of: {', '.join(known)})")
    if len(set(sources)) != len(sources):
        raise ConfigError(f"--sources {','.join(sources)}: a source is named twice")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration {duration}: expected a number of seconds > 0")
    root = Path(out) / "bags"
    runs = []
    for scen in fig.scenarios:
        for src in sources:
            cfg = resolve(scenario=scen, plant=plant, feedback=src,
                          assignments=[f"controller.w0={fig.w0}", f"controller.xi={fig.xi}"])
            if duration is not None and duration < cfg.scenario.duration:
                cfg = dataclasses.replace(
                    cfg, scenario=dataclasses.replace(cfg.scenario, duration=duration))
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
    p.write_text(json.dumps({"runs": metrics}, indent=2, allow_nan=False) + "\n")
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
    p.write_text("\n".join(lines))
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
        fig.savefig(p, dpi=100)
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
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths
