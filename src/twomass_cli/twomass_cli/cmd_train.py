"""``twomass train``, ``twomass prune`` and ``twomass train-all``: make neural estimators."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import Any

from twomass_cli.clusteropts import add_cluster_options, engine_of
from twomass_cli.examples import example
from twomass_estimators.neural.progress import prune_one, train_one

__all__ = ["register"]


def _threads(n: int) -> None:
    import torch

    torch.set_num_threads(max(1, n))


def _lm_config(args: argparse.Namespace, **defaults: Any) -> Any:
    from twomass_common.config import override
    from twomass_estimators.neural.lm import LMConfig

    values = {k: v for k, v in (("restarts", getattr(args, "restarts", None)),
                                ("epochs", args.epochs), ("seed", getattr(args, "seed", None)))
              if v is not None}
    return override(LMConfig(**defaults), values, "lm")


def _summary(model: Any) -> str:
    m = model.metrics
    return (f"{model.target} {model.arch.label()} inputs {model.design.label()}: "
            f"{model.connections} connections, eq. 12 {m['train']['eq12_percent']:.4f} % "
            f"training, {m['val']['eq12_percent']:.4f} % validation")


def _check_choices(args: argparse.Namespace) -> None:
    """Refuse a bad --arch or --target before torch is imported (one line, exit 2)."""
    from twomass_common.errors import ConfigError

    for opt, value, allowed in (("--arch", args.arch, ("ff", "cf", "linear")),
                                ("--target", args.target, ("w2", "ms"))):
        if value not in allowed:
            raise ConfigError(f"{opt} {value!r}: expected one of {', '.join(allowed)}")


def _train(args: argparse.Namespace) -> int:
    _check_choices(args)
    from twomass_common.config import override
    from twomass_estimators.neural import modelfile
    from twomass_estimators.neural.dataset import load_runs
    from twomass_estimators.neural.train import TrainConfig

    cfg = override(TrainConfig(), {k: v for k, v in vars(args).items() if k in (
        "arch", "target", "hidden", "window", "form", "block", "pole", "val_fraction",
        "seed", "dither_w1", "dither_me") and v is not None}, "train")
    cfg = dataclasses.replace(cfg, lm=_lm_config(args))
    cfg.check()
    modelfile.check_writable(args.out, force=args.force)  # the options first, then --out
    _threads(args.threads)
    runs = load_runs(args.bag)
    val_runs = load_runs(args.val_bag) if args.val_bag else []
    t0 = time.perf_counter()
    model = train_one(runs, cfg, val_runs)
    modelfile.save(model, args.out, force=args.force)
    print(f"{args.out}: {_summary(model)} ({time.perf_counter() - t0:.1f} s)")
    return 0


def _prune(args: argparse.Namespace) -> int:
    from twomass_common.config import override
    from twomass_common.errors import ModelFileError
    from twomass_estimators.neural import modelfile
    from twomass_estimators.neural.dataset import load_runs
    from twomass_estimators.neural.prune import PruneConfig

    model = modelfile.load(args.model)
    cfg = override(PruneConfig(), {"tries": args.tries}, "prune")
    cfg = dataclasses.replace(cfg, lm=_lm_config(args, epochs=150, restarts=1, max_fail=30))
    modelfile.check_writable(args.out, force=args.force)  # before the pruning's minutes
    _threads(args.threads)
    runs = load_runs(args.bag)
    val_runs = load_runs(args.val_bag) if args.val_bag else []
    t0 = time.perf_counter()
    try:
        out = prune_one(model, runs, cfg, val_runs)
    except ModelFileError as exc:
        raise ModelFileError(f"model file '{args.model}': {exc}") from None
    modelfile.save(out, args.out, force=args.force)
    print(f"{args.out}: {_summary(out)}; {model.connections} -> {out.connections} "
          f"connections in {len(out.history) - 1} steps ({time.perf_counter() - t0:.1f} s)")
    return 0


def _train_all(args: argparse.Namespace) -> int:
    _threads(args.threads)
    if args.params or args.out:
        from twomass_common.errors import ConfigError
        from twomass_sim.trainplant import train_for_plant

        if not (args.params and args.out):
            raise ConfigError("train-all --params FILE needs --out DIR (and --out needs "
                              "--params): the model set of that plant goes into DIR")
        names = tuple(n.strip() for n in args.only.split(",") if n.strip()) or None
        files = train_for_plant(args.params, args.out, restarts=args.restarts, names=names)
        print(f"{args.out}: {len(files)} model files for the plant of {args.params}; use "
              f"them with --model {args.out}")
        return 0
    with engine_of(args, preload=("twomass_sim.trainall",)) as engine:
        # The workers start (and import) while this process imports the training code.
        engine.start()
        from twomass_estimators.neural.register import PLUS
        from twomass_sim.trainall import train_all

        presets = [p.strip() for p in args.presets.split(",") if p.strip()]
        others = [p for p in presets if p != PLUS]
        models = Path(args.models) if args.models else None
        if others or not presets:
            train_all(others, work=Path(args.work), models=models, restarts=args.restarts,
                      engine=engine, threads=args.threads)
        if PLUS in presets:
            from twomass_sim.trainplus import train_plus

            train_plus(work=Path(args.work), models=models, restarts=args.restarts,
                       engine=engine, threads=args.threads)
    return 0


def _bag_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--bag", required=True, nargs="+", action="extend", metavar="BAG",
                   help="training bag(s) (repeatable)")
    p.add_argument("--val-bag", nargs="+", action="extend", default=[], metavar="BAG",
                   help="validation bag(s); default: hold out 20%% of the training data in "
                   "500-sample blocks")
    p.add_argument("--epochs", type=int, help="most Levenberg-Marquardt epochs per run")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default: 1)")


def _force_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help="replace an existing model file "
                   "(never a link or anything but a regular file)")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``train``, ``prune`` and ``train-all``."""
    p = sub.add_parser("train", help="train one neural estimator (Levenberg-Marquardt)")
    _bag_options(p)
    p.add_argument("--arch", required=True, help="ff, cf or linear")
    p.add_argument("--target", required=True, help="w2 or ms")
    p.add_argument("--out", required=True, metavar="MODEL", help="model file to write (.json)")
    _force_option(p)
    p.add_argument("--hidden", type=int, help="hidden units (default 8)")
    p.add_argument("--window", type=int, help="samples or filters per signal (default 3)")
    p.add_argument("--form", help="raw, diff (default), laguerre or observer (Laguerre "
                   "filters and a steady-state Kalman filter's estimate, as nn_plus)")
    p.add_argument("--block", type=int, help="samples per block mean (default 1)")
    p.add_argument("--pole", type=float, help="Laguerre pole (laguerre and observer forms)")
    p.add_argument("--val-fraction", type=float, help="held-out share (default 0.2)")
    p.add_argument("--restarts", type=int, help="random restarts (default 6)")
    p.add_argument("--seed", type=int, help="seed (default 0)")
    p.add_argument("--dither-w1", type=float, metavar="STD", help="white noise [p.u.] added "
                   "to the measured w1 of the training inputs (default 0; lowers the "
                   "network's noise gain, see docs/robustness.md)")
    p.add_argument("--dither-me", type=float, metavar="STD", help="the same for the "
                   "measured me (default 0)")
    example(p, "twomass train --bag run2 --arch ff --target w2 --out ff_w2.json",
            "twomass train --bag training_rig --arch cf --target ms --form laguerre "
            "--window 8 --hidden 3 --pole 0.85 --out cf_ms.json")
    p.set_defaults(func=_train)

    q = sub.add_parser("prune", help="prune a network as the paper's section 4")
    q.add_argument("model", metavar="MODEL", help="trained model file")
    _bag_options(q)
    q.add_argument("--out", required=True, metavar="MODEL", help="pruned model file to write")
    _force_option(q)
    q.add_argument("--tries", type=int, default=3, help="best removals retrained per step "
                   "before concluding that none lowers the error (default 3; 1: strictly "
                   "greedy)")
    example(q, "twomass prune ff_w2.json --bag run2 --out ff_w2_opt.json",
            "twomass prune ff_w2.json --bag run2 --out ff_w2_greedy.json --tries 1")
    q.set_defaults(func=_prune)

    a = sub.add_parser("train-all", help="simulate the training runs and remake every "
                       "shipped model (clean and rig)")
    a.add_argument("--presets", default="clean,rig", help="measurement presets (default "
                   "clean,rig), or the sets rig_robust (randomised plants) and rig_plus "
                   "(nn_plus: random profiles and randomised plants)")
    a.add_argument("--work", default="/tmp/twomass-train-all", help="folder for the "
                   "simulated bags (default /tmp/twomass-train-all)")
    a.add_argument("--models", help="where to write the model sets (default: the shipped "
                   "models folder of the package)")
    a.add_argument("--restarts", type=int, help="random restarts per network (default 6)")
    a.add_argument("--threads", type=int, default=1, help="torch threads per network "
                   "(default: 1)")
    a.add_argument("--params", metavar="PLANT.yaml", help="train for this plant (e.g. from "
                   "twomass identify) instead of the presets; needs --out")
    a.add_argument("--out", metavar="DIR", help="with --params: folder for the model set "
                   "(networks and observer files; use it with --model DIR)")
    a.add_argument("--only", default="", metavar="NAMES", help="with --params: only these "
                   "estimators (e.g. nn_ff,kalman)")
    add_cluster_options(a)
    example(a, "twomass train-all --models my_models/   # about 3 minutes; then "
            "--model nn_ff=my_models/rig",
            "twomass train-all --presets clean --restarts 2 --models quick_models/",
            "twomass train-all --params lab1_plant.yaml --out lab1_models/  # then "
            "--model lab1_models")
    a.set_defaults(func=_train_all)
