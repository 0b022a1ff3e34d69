"""``twomass experiment fig8|fig10|robustness|montecarlo``: closed-loop experiments, the plant
sweep and the Monte Carlo over plant tolerances."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from twomass_sim.experiment import PlannedRun

from twomass_cli.clusteropts import add_cluster_options, engine_of
from twomass_cli.examples import example

__all__ = ["register"]


def _graph_runner(graph: str) -> Callable[[PlannedRun], str]:
    """A run on the node graph in lockstep, recorded into the run's bag."""
    from twomass_bringup.launcher import run_graph

    def run(r: PlannedRun) -> str:
        r.bag.parent.mkdir(parents=True, exist_ok=True)
        # A shortened run is not the built-in scenario: a name that is not built in makes
        # the launcher hand the nodes the resolved scenario as a file.
        scenario = f"{r.scenario} (first {r.cfg.scenario.duration:g} s)" if r.shortened \
            else r.scenario
        res = run_graph(r.cfg, scenario=scenario, graph=graph, mode="lockstep",
                        record=str(r.bag), say=lambda s: None)
        if res.code != 0:
            return f"{res.message} (node logs in {res.logs})"
        return ""

    return run


def _names(text: str) -> tuple[str, ...]:
    return tuple(s.strip() for s in text.split(",") if s.strip())


def _factors(text: str) -> tuple[float, ...]:
    from twomass_common.errors import ConfigError

    out = []
    for s in _names(text):
        try:
            out.append(float(s))
        except ValueError:
            raise ConfigError(f"--factors {text}: {s!r} is not a number (expected a "
                              "comma-separated list of numbers > 0, e.g. 0.5,1,2)") from None
    return tuple(out)


def _robustness(args: argparse.Namespace) -> int:
    from twomass_common.errors import ConfigError
    from twomass_sim import experiment as ex
    from twomass_sim.cluster import Task

    if args.vary is not None:
        raise ConfigError("--vary: an option of montecarlo (expected --param and --factors "
                          "for robustness)")
    if args.graph or args.sources is not None:
        raise ConfigError(f"{'--graph' if args.graph else '--sources'}: not an option of "
                          "robustness (expected --param, --factors, --estimators)")
    out = Path(args.out)
    points = ex.robustness_plan(
        out, params=tuple(args.param or ("plant.T2",)),
        factors=ex.ROBUST_FACTORS if args.factors is None else _factors(args.factors),
        plant=args.plant, estimators=ex.ROBUST_ESTIMATORS if args.estimators is None
        else _names(args.estimators), duration=args.duration)
    ex.check_out(out)
    metrics = {}
    failed: list[str] = []
    t0 = time.perf_counter()
    runs_of = [r for pt in points for r in (pt.open_loop, *pt.closed)]
    with engine_of(args) as engine:
        whys = engine.run([Task(r.key, ex.run_offline, (r,)) for r in runs_of], "runs")
        failed += [f"run {r.key} stopped: {why}" for r, why in zip(runs_of, whys,
                                                                    strict=True) if why]
        found = engine.run([Task(pt.key, ex.point_metrics, (pt,)) for pt in points],
                           "metrics")
    for pt, point_m in zip(points, found, strict=True):
        metrics[pt.key] = point_m
        for est, m in metrics[pt.key].items():
            print(f"robustness {pt.key} {est}: eq. 12 w2 {_num(m['eq12_w2'], '.3f')} %, ms "
                  f"{_num(m['eq12_ms'], '.3f')} %; closed loop ITAE {_num(m['itae'], '.5f')}, "
                  f"torsion RMS {_num(m['torsion_rms'], '.5f')} p.u."
                  f"{'' if m['stable'] else ', UNSTABLE'}", flush=True)
    ex.write_robustness_metrics(out, metrics)
    ex.write_robustness_table(out, points, metrics, plant=args.plant)
    plots = ex.write_robustness_plots(out, points, metrics)
    runs = len(points) * (1 + len(points[0].closed))
    print(f"robustness: {len(points)} points, {runs} runs (offline, {engine.describe()}) in "
          f"{time.perf_counter() - t0:.1f} s; {out / 'metrics.json'}, {out / 'table.md'}, "
          f"{', '.join(p.name for p in plots)}; bags in {out / 'bags'}")
    # A run that stopped is a finding of the sweep (unstable), not a failure of the command.
    for line in failed:
        print(f"twomass: note: {line}", file=sys.stderr)
    return 0


def _montecarlo(args: argparse.Namespace) -> int:
    from twomass_common.errors import ConfigError
    from twomass_sim import experiment as ex
    from twomass_sim import montecarlo as mc
    from twomass_sim.cluster import Task

    extra = next((o for o, v in (("--graph", args.graph), ("--sources", args.sources),
                                 ("--param", args.param), ("--factors", args.factors))
                  if v is not None), None)
    if extra:
        raise ConfigError(f"{extra}: not an option of montecarlo (expected --plants, "
                          "--seed, --vary, --estimators, --closed-loop)")
    if args.vary is None:
        raise ConfigError("montecarlo: --vary is required (expected e.g. "
                          "plant.T2=0.5:2,plant.Tc=0.8:1.25,plant.eps=0:0.04)")
    out = Path(args.out)
    varies = mc.parse_vary(args.vary)
    estimators = mc.MC_ESTIMATORS if args.estimators is None else _names(args.estimators)
    # The nominal point checks the estimators, the preset and --duration up front.
    ex.robustness_plan(out, factors=(1.0,), plant=args.plant, estimators=estimators,
                       duration=args.duration)
    plants = mc.draw(varies, args.plants, args.seed, plant=args.plant)
    ex.check_out(out)
    engine = engine_of(args)
    t0 = time.perf_counter()
    tasks = [Task(f"plant {i}", mc.plant_results,
                  (f"plant {i}", params, args.plant, estimators, args.closed_loop,
                   args.duration)) for i, params in enumerate(plants)]
    with engine:
        results = engine.run(tasks, "montecarlo")
    rows = [{"params": params, "results": res}
            for params, res in zip(plants, results, strict=True)]
    summ = mc.summary(rows, estimators)
    out.mkdir(parents=True, exist_ok=True)
    mc.write_metrics(out, rows, summ)
    mc.write_table(out, varies, summ, n=len(plants), seed=args.seed, plant=args.plant,
                   closed_loop=args.closed_loop)
    plots = mc.write_plots(out, rows, estimators)
    for est, s in summ.items():
        share = s["stable_share"]
        print(f"montecarlo {est}: eq. 12 w2 p95 {_num(s['eq12_w2']['p95'], '.3f')} %, ms p95 "
              f"{_num(s['eq12_ms']['p95'], '.3f')} %"
              + ("" if share is None else f"; stable {100 * share:.1f} %"))
    print(f"montecarlo: {len(plants)} plants ({engine.describe()}) in "
          f"{time.perf_counter() - t0:.1f} s; {out / 'metrics.json'}, {out / 'table.md'}, "
          f"{', '.join(p.name for p in plots)}")
    return 0


def _num(x: object, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _run(args: argparse.Namespace) -> int:
    from twomass_common.errors import ConfigError
    from twomass_sim import experiment as ex
    from twomass_sim.cluster import Task

    if args.figure == "robustness":
        return _robustness(args)
    if args.figure == "montecarlo":
        return _montecarlo(args)
    extra = next((o for o, v in (("--param", args.param), ("--factors", args.factors),
                                 ("--estimators", args.estimators), ("--vary", args.vary))
                  if v is not None), None)
    if extra:
        raise ConfigError(f"{extra}: an option of robustness only (expected --sources or "
                          f"--graph for {args.figure})")
    out = Path(args.out)
    sources = ex.SOURCES if args.sources is None else tuple(
        s.strip() for s in args.sources.split(",") if s.strip())
    runs = ex.plan(args.figure, out, plant=args.plant, sources=sources,
                   duration=args.duration)
    ex.check_out(out)
    engine = engine_of(args)
    if args.graph and not engine.in_process:
        raise ConfigError("--graph: runs in this process (expected no --workers or "
                          "--scheduler with it)")
    how = f"graph {args.graph}, lockstep" if args.graph else f"offline, {engine.describe()}"
    metrics: dict[str, dict[str, float | None]] = {}
    tables = {}
    failed: list[str] = []
    t0 = time.perf_counter()
    if args.graph:
        runner = _graph_runner(args.graph)
        done = []
        for r in runs:
            why = runner(r)
            done.append((why, *(ex.metrics_of(r) if r.bag.exists() else (None, None))))
    else:
        with engine:
            done = engine.run([Task(r.key, ex.measured_run, (r,)) for r in runs], "runs")
    for r, (why, run_m, table) in zip(runs, done, strict=True):
        if why:
            failed.append(f"run {r.key} stopped: {why}")
        if run_m is None:
            continue
        metrics[r.key], tables[r.key] = run_m, table
        m = metrics[r.key]
        eq = "" if m["eq12_w2"] is None else (f", eq. 12 w2 {m['eq12_w2']:.3f} %, ms "
                                              f"{m['eq12_ms']:.3f} %")
        print(f"{args.figure} {r.key}: ITAE {m['itae']:.5f}, torsion RMS "
              f"{m['torsion_rms']:.5f} p.u.{eq}", flush=True)
    ex.write_metrics(out, metrics)
    ex.write_table(out, args.figure, metrics, plant=args.plant, graph=args.graph)
    plots = ex.write_plots(out, args.figure, runs, tables)
    print(f"{args.figure}: {len(metrics)} runs ({how}) in {time.perf_counter() - t0:.1f} s; "
          f"{out / 'metrics.json'}, {out / 'table.md'}, "
          f"{', '.join(p.name for p in plots)}; bags in {out / 'bags'}")
    for line in failed:
        print(f"twomass: error: {line}", file=sys.stderr)
    return 1 if failed else 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``experiment``."""
    p = sub.add_parser("experiment", help="the closed-loop experiments of the paper's "
                       "Figs. 8 and 10 (every feedback source) and the robustness sweep "
                       "(estimators on a changed plant): metrics, table and plots")
    # Choices are checked by twomass_sim.experiment.plan: ``twomass --help`` stays quick.
    p.add_argument("figure", metavar="fig8|fig10|robustness|montecarlo", help="fig8: scenario "
                   "closed_loop, w0 = 40, xi = 0.7; fig10: scenarios rig_02 and rig_04, "
                   "w0 = 45, xi = 1; robustness: plant parameters scaled, estimators keep "
                   "their nominal models (open loop on testing, closed loop on closed_loop); "
                   "montecarlo: the same on plants drawn from --vary")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="new (or empty) folder for bags/, metrics.json, table.md and PNGs")
    p.add_argument("--plant", default="rig", metavar="PRESET",
                   help="plant preset: rig, clean or ideal (default: rig)")
    p.add_argument("--sources", default=None, metavar="A,B",
                   help="feedback sources to run: true, none or estimator names (default: "
                   "true,none,nn_ff,nn_cf,nn_ff_opt,kalman,luenberger)")
    p.add_argument("--graph", nargs="?", const="default", default=None, metavar="GRAPH",
                   help="run through the ROS node graph in lockstep (graph description, "
                   "default: default) instead of the offline simulator")
    p.add_argument("--param", action="append", default=None, metavar="SECTION.NAME",
                   help="robustness: plant parameter to sweep, repeatable, each in turn "
                   "(default plant.T2; also plant.Tc, plant.eps, plant.ppr, plant.me_noise, "
                   "plant.T1, the friction and plant.Tm)")
    p.add_argument("--factors", default=None, metavar="F,F",
                   help="robustness: factors on the preset's nominal value (default "
                   "0.5,0.75,1,1.5,2)")
    p.add_argument("--estimators", default=None, metavar="A,B",
                   help="robustness and montecarlo (default kalman,luenberger,nn_ff_opt,"
                   "nn_ff_robust): estimators (default kalman,kalman_adaptive,luenberger,"
                   "nn_ff,nn_cf,nn_ff_opt,nn_ff_robust,nn_cf_robust,nn_plus)")
    example(p, "twomass experiment fig8 --out fig8/             # closed_loop, w0 = 40, xi = 0.7",
            "twomass experiment fig10 --out fig10/           # rig_02 and rig_04, w0 = 45, xi = 1",
            "twomass experiment fig8 --out fig8g/ --graph    # the same runs on the node graph",
            "twomass experiment fig8 --out fig8s/ --sources true,none,nn_ff_opt")
    p.add_argument("--plants", type=int, default=100, metavar="N",
                   help="montecarlo: plants to draw (default 100)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="montecarlo: seed of the draws (default 0)")
    p.add_argument("--vary", default=None, metavar="plant.NAME=LO:HI,...",
                   help="montecarlo: ranges as factors of the nominal value, uniform, or "
                   "log-uniform as plant.NAME=log:LO:HI (e.g. "
                   "plant.T2=0.5:2,plant.Tc=0.8:1.25,plant.eps=0:0.04)")
    p.add_argument("--closed-loop", action="store_true",
                   help="montecarlo: also run closed_loop with each estimator fed back")
    add_cluster_options(p)
    # For tests: cut every run short (s).
    p.add_argument("--duration", type=float, default=None, help=argparse.SUPPRESS)
    p.set_defaults(func=_run)
