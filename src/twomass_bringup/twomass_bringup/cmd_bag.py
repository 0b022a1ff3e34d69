"""``twomass bag ...``: bag tools (export; record, play, info and repair join here)."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def _export(args: argparse.Namespace) -> int:
    from twomass_bringup.export import export_csv

    n = export_csv(args.bag, args.csv)
    print(f"{args.csv}: {n} rows")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``bag`` group."""
    p = sub.add_parser("bag", help="inspect, export, record and replay bags")
    bag = p.add_subparsers(dest="bag_command", metavar="BAGCOMMAND", required=True)
    e = bag.add_parser("export", help="write one CSV row per control sample")
    e.add_argument("bag", metavar="BAG")
    e.add_argument("--csv", required=True, metavar="OUT")
    e.set_defaults(func=_export)
