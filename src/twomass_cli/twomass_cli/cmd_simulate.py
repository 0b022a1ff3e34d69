"""``twomass simulate``: the closed loop offline, written as a bag."""

from __future__ import annotations

import argparse
import os

from twomass_cli.examples import example

__all__ = ["add_run_options", "register"]


def add_run_options(p: argparse.ArgumentParser) -> None:
    """Options that define a run, shared by ``simulate`` and ``launch``."""
    p.add_argument("--scenario", default="closed_loop",
                   help="built-in scenario name or a scenario YAML file (default: closed_loop)")
    p.add_argument("--plant", default="rig", metavar="PRESET",
                   help="plant preset: rig, clean or ideal (default: rig)")
    p.add_argument("--feedback", default="true", metavar="SOURCE",
                   help="what feeds w2 and ms back: true, none, or an estimator name")
    p.add_argument("--estimators", default="", metavar="NAMES",
                   help="comma-separated estimators to run alongside (their estimates are "
                   "recorded)")
    p.add_argument("--params", metavar="FILE", help="YAML file with plant: and controller: "
                   "sections of parameter overrides")
    p.add_argument("--model", metavar="DIR", help="model folder of every estimator run "
                   "(e.g. from train-all --params --out DIR); default: the preset's")
    p.add_argument("--set", dest="assignments", action="append", default=[],
                   metavar="SECTION.NAME=VALUE", help="override one parameter, e.g. "
                   "plant.eps=0.03 (repeatable)")


def config_from(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """Resolve the run options of ``args`` into a RunConfig."""
    from twomass_sim.runconfig import resolve

    ests = tuple(e.strip() for e in args.estimators.split(",") if e.strip())
    cfg = resolve(scenario=args.scenario, plant=args.plant, feedback=args.feedback,
                  estimators=ests, params_file=args.params, assignments=args.assignments)
    if getattr(args, "model", None):
        import dataclasses

        from twomass_common.errors import ConfigError

        if not os.path.isdir(args.model):
            raise ConfigError(f"--model {args.model!r}: expected a model folder")
        cfg = dataclasses.replace(cfg, models={e: args.model for e in cfg.estimators})
    return cfg


def _run(args: argparse.Namespace) -> int:
    from twomass_common.errors import TwomassError
    from twomass_sim import simulate

    if args.repeat:
        from twomass_bags.bagio import read_run
        from twomass_common.errors import BagError
        from twomass_sim.runconfig import from_record

        info = read_run(args.repeat).info
        if not info:
            raise BagError(f"bag '{args.repeat}' has no /twomass/run_info to repeat")
        cfg = from_record(info, args.repeat)
    else:
        cfg = config_from(args)
    drops = None
    if args.drop_samples:
        from twomass_sim.drops import parse_drops

        drops = parse_drops(args.drop_samples)
    summary = simulate.run(cfg, drops)
    counts = simulate.write_run(args.out, cfg, summary.result, storage=args.storage,
                                compress=not args.no_compress,
                                drops=args.drop_samples or "")
    res = summary.result
    n = res.n
    e = res.state[:n, 1] - res.w_ref[:n]
    print(f"{cfg.scenario.name}: {n} samples, {summary.duration:.3f} s simulated in "
          f"{summary.wall:.3f} s ({summary.duration / max(summary.wall, 1e-9):.0f}x real "
          f"time); plant {cfg.preset}, feedback {cfg.feedback}")
    print(f"bag {args.out}: " + ", ".join(f"{t} {c}" for t, c in counts.items()))
    if n:
        print(f"load speed: final {res.state[n - 1, 1]:+.4f} p.u., mean |w2 - w_ref| "
              f"{abs(e).mean():.4f} p.u.; |me_ref| max {abs(res.command[:n, 0]).max():.3f} p.u.")
    if res.error:
        raise TwomassError(f"run stopped: {res.error}; the {n} samples before it are in "
                           f"{args.out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``simulate``."""
    p = sub.add_parser("simulate", help="run the closed loop offline and write a bag")
    add_run_options(p)
    p.add_argument("--out", required=True, metavar="BAG", help="bag folder to create")
    p.add_argument("--repeat", metavar="BAG", help="repeat the run recorded in BAG (its "
                   "scenario, preset, seed and every parameter); other run options are ignored")
    p.add_argument("--drop-samples", metavar="SPEC", default="",
                   help="drop measured samples as a late real-time run does: T:MS[,T:MS...] "
                   "(gap start T in s, length MS in ms; e.g. 0.163:2,1.0:21). The plant "
                   "runs on; estimators and controller see no sample in a gap")
    p.add_argument("--storage", default="mcap", choices=("mcap", "sqlite3"))
    p.add_argument("--no-compress", action="store_true", help="write without zstd")
    example(p, "twomass simulate --scenario closed_loop --plant rig --feedback true --out run1",
            "twomass simulate --scenario testing --plant clean --estimators nn_ff_opt,kalman "
            "--out run2",
            "twomass simulate --scenario rig_02 --feedback nn_ff_opt --set controller.w0=45 "
            "--out run6",
            "twomass simulate --repeat run1 --out run1_again",
            "twomass simulate --feedback kalman --estimators kalman --drop-samples "
            "0.163:2,1.0:21 --out run7")
    p.set_defaults(func=_run)
