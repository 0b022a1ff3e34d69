"""``twomass launch``: run a scenario on the graph of node processes."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
from pathlib import Path

from twomass_cli.cmd_simulate import add_run_options, config_from
from twomass_cli.cmd_view import add_view_options, check_address, viewer_beside
from twomass_cli.examples import example

__all__ = ["check_options", "register"]


def check_options(rate: float, record: str | None) -> None:
    """Refuse ``--rate`` and ``--record`` values the graph would only fail on once started."""
    from twomass_common.errors import ConfigError

    if not (math.isfinite(rate) and rate >= 0):
        raise ConfigError(f"--rate {rate}: expected a finite number >= 0 (0: as fast as "
                          "possible)")
    if record is not None:
        bag = Path(record)
        if not record.strip() or bag.name in ("", ".", ".."):
            raise ConfigError(f"--record {record!r}: expected the path of a new bag folder")
        from twomass_common.files import refuse_existing

        refuse_existing(record, "output bag", hint="choose another --record or delete that "
                        "bag")
        parent = bag.resolve().parent
        if not parent.is_dir():
            raise ConfigError(f"output bag '{record}': folder '{bag.parent}' does not exist")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise ConfigError(f"output bag '{record}': folder '{bag.parent}' is not writable")


def _names(nodes: str | None) -> list[str] | None:
    """``--nodes a,b`` as a list (None: every node of the graph)."""
    if nodes is None:
        return None
    return [n.strip() for n in nodes.split(",") if n.strip()]


def _run(args: argparse.Namespace) -> int:
    from twomass_nodes.locks import domain_lock

    # Held from the first moment, before the launcher's imports (twomass_nodes.locks).
    with domain_lock(os.environ.get("ROS_DOMAIN_ID", "0"), whole_graph=args.nodes is None):
        return _launch(args)


def _launch(args: argparse.Namespace) -> int:
    from twomass_bringup.launcher import run_graph

    check_options(args.rate, args.record)
    cfg = config_from(args)
    if args.view:
        check_address("127.0.0.1", args.view_port, "--view-port")
    with viewer_beside("127.0.0.1", args.view_port) if args.view else contextlib.nullcontext():
        res = run_graph(cfg, scenario=args.scenario, graph=args.graph, mode=args.mode,
                        rate=args.rate, record=args.record, keep_running=args.keep_running,
                        storage=args.storage, nodes=_names(args.nodes), run_id=args.run_id,
                        realtime_priority=args.realtime_priority, cpus=args.cpus)
    for name, d in sorted(res.diagnostics.items()):
        print(f"twomass launch: {name}: {d.get('ticks', '?')} periods, missed "
              f"{d.get('missed', '?')} ({float(d.get('missed_share', 0)) * 100:.2f} %), "
              f"jitter p50 {d.get('jitter_p50_us', '?')} us, p99 {d.get('jitter_p99_us', '?')} "
              f"us, max {d.get('jitter_max_us', '?')} us")
    if res.code == 0:
        print(f"twomass launch: {res.message}")
        if args.mode == "realtime" and (warning := res.keep_up_warning()):
            print(f"twomass launch: warning: {warning}")
        if args.record:
            print(f"twomass launch: bag {args.record}")
    else:
        print(f"twomass: error: {res.message} (node logs in {res.logs})", file=sys.stderr)
    return res.code


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``launch``."""
    p = sub.add_parser("launch", help="run a scenario on the ROS 2 graph of node processes")
    add_run_options(p)
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                   help="lockstep: the plant steps when the command arrived (deterministic, "
                   "default); realtime: every node on wall-clock timers")
    p.add_argument("--rate", type=float, default=0.0, metavar="R",
                   help="lockstep real-time factor: 1.0 runs at wall-clock speed "
                   "(default 0: as fast as the graph allows)")
    p.add_argument("--record", metavar="BAG", help="record the run into this bag folder")
    p.add_argument("--storage", default="mcap", choices=("mcap", "sqlite3"))
    p.add_argument("--keep-running", action="store_true",
                   help="after the scenario, keep the graph up (holding the last values) "
                   "until Ctrl-C")
    p.add_argument("--graph", default="default", metavar="FILE",
                   help="graph description: a name in ros_ws/graphs or a YAML file "
                   "(default: default)")
    p.add_argument("--nodes", metavar="NAME[,NAME...]",
                   help="start only these nodes of the graph (names as in twomass node list, "
                   "e.g. plant,reference); the others are started on other hosts with "
                   "their own --nodes. The host with the plant coordinates the run "
                   "(docs/hosts.md)")
    p.add_argument("--run-id", metavar="ID",
                   help="the run's id: the coordinating host uses it, a joining host refuses "
                   "any other run (default: the coordinator makes one)")
    p.add_argument("--realtime-priority", type=int, default=0, metavar="N",
                   help="run the sample nodes with SCHED_FIFO priority N (1-99; default 0: "
                   "normal scheduling)")
    p.add_argument("--cpus", metavar="PLAN",
                   help="pin the sample nodes to CPUs: auto (plant and reference on the "
                   "first, controller and estimators on the second), none, or "
                   "NAME=CPU,... with a node name or role")
    add_view_options(p)
    example(p, "twomass launch --scenario rig_02 --plant rig --feedback nn_ff_opt --record run3",
            "twomass launch --graph fast --scenario closed_loop --feedback nn_ff_opt",
            "twomass launch --scenario closed_loop --mode realtime --keep-running   # Ctrl-C",
            "twomass launch --scenario closed_loop --set controller.w0=45 --set controller.xi=1")
    p.set_defaults(func=_run)
