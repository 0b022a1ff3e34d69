"""``twomass evaluate`` (every estimator over a run) and ``twomass study`` (structures)."""

from __future__ import annotations

import argparse
from pathlib import Path

from twomass_cli.clusteropts import add_cluster_options, engine_of
from twomass_cli.examples import example

__all__ = ["register"]


def _models(args: argparse.Namespace, names: list[str]) -> dict[str, str]:
    """``--model`` items: NAME=PATH, or one folder for every estimator of --estimators."""
    models = {}
    folder = None
    for item in args.model:
        name, sep, path = item.partition("=")
        if not sep:
            if Path(item).is_dir():  # one folder for every estimator
                folder = item
                continue
            from twomass_common.errors import ConfigError

            raise ConfigError(f"--model {item!r}: expected NAME=PATH or a model folder")
        models[name.strip()] = path.strip()
    if folder is not None:
        if not names:
            from twomass_common.errors import ConfigError

            raise ConfigError(f"--model {folder}: a folder for every estimator needs "
                              "--estimators NAMES (the ones that folder holds)")
        models = {n: models.get(n, folder) for n in names}
    return models


def _suite(args: argparse.Namespace, names: list[str]) -> int:
    import json

    from twomass_common.errors import ConfigError
    from twomass_estimators.evaluation.evaluate import check_folder
    from twomass_sim.suite import evaluate_suite, format_suite

    if args.bag:
        raise ConfigError("--suite with --bag: give one (--suite simulates its own runs)")
    if args.preset:
        raise ConfigError("--suite with --preset: the suite's plant is --plant")
    if args.out:
        check_folder(args.out, ["suite.json"], force=args.force)
    profiles = None
    if args.profiles is not None:
        profiles = [p.strip() for p in args.profiles.split(",") if p.strip()]
    models = _models(args, names)
    with engine_of(args) as engine:
        result = evaluate_suite(names or None, plant=args.plant or "rig", profiles=profiles,
                                models=models, engine=engine)
    print(format_suite(result))
    if args.out:
        from twomass_common.files import OutputFiles, os_reason

        d = Path(args.out)
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"output folder '{args.out}': cannot create "
                              f"({os_reason(exc)})") from None
        with OutputFiles("output file", force=args.force) as files:
            files.write_text(d / "suite.json", json.dumps(result, indent=1,
                                                          allow_nan=False) + "\n")
        print(f"wrote {d / 'suite.json'}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from twomass_common.errors import ConfigError
    from twomass_estimators.evaluation.evaluate import (
        check_folder,
        evaluate_run,
        format_table,
        write_outputs,
    )

    names = [n.strip() for n in args.estimators.split(",") if n.strip()]
    if args.suite:
        return _suite(args, names)
    if args.profiles is not None or args.plant is not None:
        raise ConfigError("--profiles and --plant go with --suite (a bag says its plant)")
    if not args.bag or not args.out:
        raise ConfigError(f"{'--bag' if not args.bag else '--out'}: missing (expected "
                          "--bag BAG --out DIR, or --suite)")
    check_folder(args.out, ["metrics.json", "estimates.csv"], force=args.force)
    models = _models(args, names)
    ev = evaluate_run(args.bag, names=names or None, preset=args.preset, models=models)
    files = write_outputs(ev, args.out, plots=not args.no_plots, force=args.force)
    print(format_table(ev))
    print(f"wrote {len(files)} files into {args.out}: " + ", ".join(p.name for p in files))
    return 0


def _ints(text: str, what: str) -> list[int]:
    from twomass_common.errors import ConfigError

    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"{what} {text!r}: expected comma-separated integers") from None
    if not out or min(out) < 1:
        raise ConfigError(f"{what} {text!r}: expected integers >= 1")
    return out


def _study(args: argparse.Namespace) -> int:
    import json
    import math

    import torch

    from twomass_common.config import override
    from twomass_common.files import OutputFiles
    from twomass_estimators.evaluation.plots import plot_study
    from twomass_estimators.evaluation.study import format_study, study_cell, study_configs
    from twomass_estimators.neural.dataset import load_runs
    from twomass_estimators.neural.lm import LMConfig
    from twomass_estimators.neural.train import TrainConfig
    from twomass_sim.cluster import Task

    torch.set_num_threads(max(1, args.threads))
    windows = _ints(args.windows, "--windows")
    hiddens = _ints(args.hidden, "--hidden")
    archs = [a.strip() for a in args.archs.split(",") if a.strip()]
    targets = [t.strip() for t in args.targets.split(",") if t.strip()]
    # Options not given keep TrainConfig's input design, whose defaults are InputDesign's.
    base = override(TrainConfig(), {k: v for k, v in (("form", args.form), ("pole", args.pole),
                                    ("block", args.block)) if v is not None}, "study")
    for a in archs:
        override(base, {"arch": a}, "study").check()
    for t in targets:
        override(base, {"target": t}, "study").check()
    lm = override(LMConfig(), {"restarts": args.restarts, "epochs": args.epochs}, "study")
    runs = load_runs(args.bag)
    tests = load_runs(args.test_bag) if args.test_bag else []
    cells = study_configs(windows=windows, hiddens=hiddens, archs=archs, targets=targets,
                          base=base, lm=lm)
    # One cell is one task; the engine's bar counts them.
    with engine_of(args) as engine:
        rows = engine.run([Task(f"{c.target} {c.arch} window {c.window} hidden {c.hidden}",
                                study_cell, (runs, tests, c, args.threads)) for c in cells],
                          "study")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from twomass_common.errors import ConfigError
        from twomass_common.files import os_reason

        raise ConfigError(f"output folder '{args.out}': cannot create "
                          f"({os_reason(exc)})") from None
    # A cell whose training diverged has no error to report: null, so the file stays
    # strict JSON (NaN and Infinity are not JSON). A study is remade in place: force.
    strict = [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
               for k, v in r.items()} for r in rows]
    keys = list(rows[0])
    files = OutputFiles("study file", force=True)
    with files:
        files.write_text(out / "study.json", json.dumps(
            {"rows": strict, "bags": args.bag, "test_bags": args.test_bag}, indent=1,
            allow_nan=False) + "\n")
        lines = [",".join(keys)] + [",".join(str(r[k]) for k in keys) for r in rows]
        files.write_text(out / "study.csv", "\n".join(lines) + "\n")
        png = plot_study(rows, out, files)
    print(format_study(rows))
    print(f"wrote {out / 'study.json'}, {out / 'study.csv'}, {png}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``evaluate`` and ``study``."""
    p = sub.add_parser("evaluate", help="run every estimator over a recorded run (open "
                       "loop) and score it with eq. 12; --suite: over the held-out profiles")
    p.add_argument("--bag", metavar="BAG", help="recorded or simulated run")
    p.add_argument("--out", metavar="DIR", help="folder for metrics.json, estimates.csv and "
                   "the plots (with --suite: suite.json, optional)")
    p.add_argument("--suite", action="store_true", help="simulate testing and every "
                   "held-out profile (true feedback) and score each; prints the worst-to-"
                   "testing ratio")
    p.add_argument("--profiles", metavar="NAMES", help="with --suite: held-out profiles to "
                   "run (default: triangle,low_speed,passive_w30,chirp,load_wave)")
    p.add_argument("--plant", metavar="PRESET", help="with --suite: plant preset (default: "
                   "rig)")
    p.add_argument("--estimators", default="", metavar="NAMES", help="comma-separated "
                   "subset (default: every available estimator)")
    p.add_argument("--preset", help="model set to use (default: the run's plant preset)")
    p.add_argument("--model", action="append", default=[], metavar="NAME=PATH",
                   help="model folder or W2FILE,MSFILE for one estimator (repeatable), or DIR "
                   "for every estimator of --estimators")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--force", action="store_true", help="replace files of an earlier "
                   "evaluation in DIR (never a link or anything but a regular file)")
    add_cluster_options(p)
    example(p, "twomass evaluate --bag run2 --out eval/",
            "twomass evaluate --bag run2 --out eval2/ --estimators nn_ff_opt,kalman "
            "--model nn_ff_opt=models/rig",
            "twomass evaluate --suite --estimators kalman,nn_cf,nn_cf_robust,nn_plus "
            "--out suite/")
    p.set_defaults(func=_evaluate)

    s = sub.add_parser("study", help="sweep input window and hidden size for FF and CF "
                       "networks (the paper's section 3)")
    s.add_argument("--bag", required=True, nargs="+", action="extend", metavar="BAG",
                   help="training bag(s)")
    s.add_argument("--test-bag", nargs="+", action="extend", default=[], metavar="BAG",
                   help="bag(s) to score on (default: the validation rows)")
    s.add_argument("--out", default="study", metavar="DIR", help="output folder (default "
                   "./study)")
    s.add_argument("--windows", default="1,2,3,4,5", help="samples per signal to try "
                   "(default 1,2,3,4,5)")
    s.add_argument("--hidden", default="2,4,8,12", help="hidden sizes (default 2,4,8,12)")
    s.add_argument("--archs", default="ff,cf", help="networks (default ff,cf)")
    s.add_argument("--targets", default="w2,ms", help="targets (default w2,ms)")
    s.add_argument("--form", help="input form: raw, diff (default) or laguerre")
    s.add_argument("--pole", type=float, help="Laguerre pole (laguerre form)")
    s.add_argument("--block", type=int, help="samples per block mean (default 1)")
    s.add_argument("--restarts", type=int, default=2, help="restarts per cell (default 2)")
    s.add_argument("--epochs", type=int, default=200, help="LM epochs (default 200)")
    s.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    add_cluster_options(s)
    example(s, "twomass study --bag training_clean --test-bag testing_clean --out study/",
            "twomass study --bag training_rig --test-bag testing_rig --form laguerre "
            "--pole 0.85 --windows 2,4,6,8 --hidden 2,4,6")
    s.set_defaults(func=_study)
