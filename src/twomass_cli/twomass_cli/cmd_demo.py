"""``twomass demo``: the rig with the shipped estimators, in a minute: a summary and a picture."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from twomass_cli.examples import example
from twomass_common.errors import ConfigError

__all__ = ["register"]


def _summary(bag: Path) -> None:
    """Print eq. 12 errors of every estimator and the drive's tracking; draw the run."""
    import numpy as np

    from twomass_bags.bagio import read_run, sample_table
    from twomass_estimators.evaluation.metrics import eq12
    from twomass_sim.plotting import plot_run

    cols = sample_table(read_run(bag))
    png = plot_run(cols, bag.with_name(bag.name + ".png"), title=f"twomass demo: {bag.name}")
    w2, ms = np.asarray(cols["w2"]), np.asarray(cols["ms"])
    print(f"\nrun: {bag}  ({len(w2)} samples, feedback: {sorted(set(cols['feedback']))})")
    print(f"  load speed tracking, mean |w2 - w_ref|: {np.nanmean(abs(w2 - cols['w_ref'])):.4f}"
          " p.u.")
    names = sorted({k.split(".")[0] for k in cols if k.endswith(".w2")})
    if names:
        print(f"  {'estimator':12s} {'w2 eq.12 %':>11s} {'ms eq.12 %':>11s}")
        for n in names:
            e = []
            for x, col in ((w2, f"{n}.w2"), (ms, f"{n}.ms")):
                x_hat = np.asarray(cols[col])
                ok = np.isfinite(x_hat)  # samples the estimator did not publish read as NaN
                e.append(eq12(x[ok], x_hat[ok])["eq12_percent"])
            print(f"  {n:12s} {e[0]:11.3f} {e[1]:11.3f}")
    print(f"\npicture (speeds, shaft torque true and estimated, feedback source): "
          f"{png.resolve()}")


def _invoke(argv: list[str]) -> int:
    """Run a ``simulate`` or ``launch`` command line as ``twomass`` would (errors propagate)."""
    # Not through twomass_cli.main, which imports this module: no import cycle.
    from twomass_cli import cmd_launch, cmd_simulate

    parser = argparse.ArgumentParser(prog="twomass")
    sub = parser.add_subparsers(dest="command", required=True)
    cmd_simulate.register(sub)
    cmd_launch.register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


def _run(args: argparse.Namespace) -> int:
    from twomass_estimators import registry

    names = registry.available()
    feedback = args.feedback or ("nn_ff_opt" if "nn_ff_opt" in names else "true")
    out = Path(args.out) / time.strftime("demo-%Y%m%d-%H%M%S")
    if out.exists():
        raise ConfigError(f"output bag '{out}' already exists (choose another --out or "
                          "delete it)")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {args.out}: cannot create the folder ({exc.strerror}); "
                          "choose a writable folder") from None
    # The fed-back estimator and the Kalman filter, the paper's reference on the rig:
    # few enough node processes for a 2-core machine to run the graph briskly.
    shown = [n for n in dict.fromkeys([feedback, "kalman"]) if n in names]
    common = ["--scenario", args.scenario, "--plant", args.plant, "--feedback", feedback,
              "--estimators", ",".join(shown)]
    if args.offline:
        print(f"twomass demo: offline simulator, {args.scenario} on the {args.plant} preset, "
              f"feedback from {feedback}")
        rc = _invoke(["simulate", *common, "--out", str(out)])
    else:
        print(f"twomass demo: the node graph ({args.graph}, lockstep), {args.scenario} on the "
              f"{args.plant} preset, feedback from {feedback}")
        # The `fast` graph keeps the sample loop (plant, reference, controller, fed-back
        # estimator) in one process: about twice real time on two cores.
        rc = _invoke(["launch", *common, "--graph", args.graph, "--record", str(out)])
    if rc == 0:
        _summary(out)
    return rc


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``demo``."""
    p = sub.add_parser(
        "demo", help="run the rig with the shipped estimators, summarise and draw the run",
        description="Run the closed_loop scenario on the node graph with the shipped "
        "estimators, print the eq. 12 errors and write a PNG beside the bag.")
    p.add_argument("--scenario", default="closed_loop")
    p.add_argument("--plant", default="rig", metavar="PRESET")
    p.add_argument("--feedback", default="", metavar="SOURCE",
                   help="default: nn_ff_opt when shipped, else true")
    p.add_argument("--out", default="out", metavar="DIR",
                   help="folder for the run's bag and its PNG (default: out)")
    p.add_argument("--graph", default="fast", help="graph description (default: fast)")
    p.add_argument("--offline", action="store_true", help="use the offline simulator")
    example(p, "twomass demo                        # node graph, nn_ff_opt fed back; bag, PNG",
            "twomass demo --offline --out demo/  # the same run by the offline simulator",
            "twomass demo --feedback kalman --scenario rig_02")
    p.set_defaults(func=_run)
