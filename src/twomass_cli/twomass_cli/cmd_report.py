"""``twomass report``: simulate, train, prune, evaluate and run the closed loop; one report."""

from __future__ import annotations

import argparse
import sys

from twomass_cli.clusteropts import add_cluster_options, engine_of
from twomass_cli.examples import example

__all__ = ["register"]



def _run(args: argparse.Namespace) -> int:
    import torch

    from twomass_sim.report import make_report

    # One thread: as fast as two on a shared 2-core machine, and the same results.
    torch.set_num_threads(max(1, args.threads))
    with engine_of(args) as engine:
        _, failed = make_report(args.out, quick=args.quick, engine=engine,
                                threads=args.threads)
    for line in failed:
        print(f"twomass: error: {line}", file=sys.stderr)
    return 1 if failed else 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``report``."""
    p = sub.add_parser(
        "report", help="from nothing to the paper's results: train, prune, evaluate, "
        "closed loop; report.md and report.html",
        description="Simulate the training and testing runs, train FF and CF, prune, "
        "evaluate (eq. 12, as the paper's Figs. 5-7), run the closed-loop experiments "
        "(Figs. 8 and 10) with the new models, and write the tables and plots beside the "
        "paper's figures.")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="new (or empty) folder for the report and everything it made")
    p.add_argument("--quick", action="store_true",
                   help="one restart per network, fewer and shorter closed-loop runs")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default: 1)")
    add_cluster_options(p)
    example(p, "twomass report --quick --out report-quick/  # about a minute: 1 restart",
            "twomass report --out report/                # the whole report (10-20 minutes)",
            "xdg-open report/report.html                 # one self-contained page",
            "",
            "DIR holds report.md, report.html (images inlined), settings.json and what each",
            "step wrote: bags/, models/PRESET/, eval_PRESET/, fig8/, fig10/.")
    p.set_defaults(func=_run)
