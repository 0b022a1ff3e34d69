"""``--workers`` and ``--scheduler``: where a batch command's tasks run (one helper for all)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from twomass_sim.cluster import Engine

__all__ = ["add_cluster_options", "engine_of"]


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """Add ``--workers N`` and ``--scheduler ADDRESS`` to a batch command."""
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="run the tasks on a local Dask cluster of N worker processes "
                   "(default 1: in this process, no Dask); the results are the same")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the tasks on a running Dask cluster, e.g. tcp://10.0.0.5:8786 "
                   "(default: $DASK_SCHEDULER_ADDRESS if set; docs/scale-out.md)")


def engine_of(args: argparse.Namespace, preload: tuple[str, ...] = ()) -> Engine:
    """The engine that ``--workers``/``--scheduler`` (or ``$DASK_SCHEDULER_ADDRESS``) name;
    ``preload``: the modules a local worker imports as it starts."""
    from twomass_sim.cluster import Engine

    return Engine.from_options(args.workers, args.scheduler, preload)
