"""``twomass bag ...``: bag tools (import, export, info, record, play, repair, replay)."""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import json
import sys

from twomass_cli.cmd_view import add_view_options
from twomass_cli.examples import example

__all__ = ["register"]


def _export(args: argparse.Namespace) -> int:
    from twomass_bags.export import export_csv

    n = export_csv(args.bag, args.csv, force=args.force)
    print(f"{args.csv}: {n} rows")
    return 0


def _info(args: argparse.Namespace) -> int:
    from twomass_bags.info import bag_info, format_info

    info = bag_info(args.bag)
    print(json.dumps(info, indent=2) if args.json else format_info(info))
    return 0


def _import(args: argparse.Namespace) -> int:
    from twomass_bags.importer import ImportSpec, import_file, parse_pairs

    spec = ImportSpec(time=args.time, mapping=parse_pairs(args.map, "--map", numbers=False),
                      scale=parse_pairs(args.scale, "--scale", numbers=True),
                      units=args.units, w_nominal=args.w_nominal)
    info = import_file(args.file, args.out, spec, storage=args.storage)
    counts = ", ".join(f"{t} {c}" for t, c in info["counts"].items())
    print(f"bag {args.out}: {info['samples']} samples at Ts = {info['Ts'] * 1e3:.6g} ms "
          f"({info['duration_s']:.3f} s) from {args.file}: {counts}")
    if "w2" not in info["signals"]:
        print("no load speed w2 in the file: the bag holds w1 and me (identification keeps "
              "what needs w2 at its prior)")
    return 0


def recorder_argv(output: str, topics: list[str], *, storage: str, compress: bool,
                  flush_period: float | None = None) -> list[str]:
    """Command-line arguments of ``twomass-recorder`` for these settings."""
    argv = ["--ros-args", "-p", f"output:={output}", "-p", f"storage:={storage}",
            "-p", f"compress:={'true' if compress else 'false'}"]
    if topics:
        argv += ["-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]"]
    if flush_period is not None:
        argv += ["-p", f"flush_period:={flush_period}"]
    return argv


def _record(args: argparse.Namespace) -> int:
    from twomass_nodes import recorder as recorder_node

    out = args.output or dt.datetime.now().strftime("twomass_%Y_%m_%d-%H_%M_%S")
    argv = recorder_argv(out, list(args.topics), storage=args.storage,
                         compress=not args.no_compress, flush_period=args.flush_period)
    return recorder_node.main(["twomass-recorder", *argv])


def _play(args: argparse.Namespace) -> int:
    from twomass_cli.cmd_view import check_address, viewer_beside
    from twomass_nodes.player import PlayOptions, play

    # With the viewer, the end of the bag waits for the timeline (a seek) or Ctrl-C.
    opts = PlayOptions(rate=args.rate, start_offset=args.start_offset, topics=args.topics or (),
                       loop=args.loop, clock=args.clock, wait=args.wait, paused=args.paused,
                       hold_at_end=args.view)
    opts.validate()
    span = None
    if args.view:
        from twomass_bags.bagio import open_reader

        check_address("127.0.0.1", args.view_port, "--view-port")
        reader = open_reader(args.bag)
        try:
            span = (int(reader.start_time), int(reader.end_time))
        finally:
            reader.close()
        print("twomass bag play --view: the Foxglove timeline pauses, seeks and sets the "
              "speed; at the end the player waits for a seek, Ctrl-C ends it",
              file=sys.stderr, flush=True)
    with (viewer_beside("127.0.0.1", args.view_port, playback=span) if args.view
          else contextlib.nullcontext()):
        stats = play(args.bag, opts)
    for topic in sorted(stats.counts):
        print(f"  {topic}: {stats.counts[topic]}")
    print(f"{args.bag}: {sum(stats.counts.values())} messages, {stats.bag_s:.3f} s of bag "
          f"time in {stats.wall_s:.3f} s (rate {args.rate:g}, {stats.loops} pass(es))")
    return 0


def _repair(args: argparse.Namespace) -> int:
    from twomass_bags.repair import needs_repair, repair

    if not args.force and not needs_repair(args.bag):
        print(f"{args.bag}: complete, nothing to repair")
        return 0
    rep = repair(args.bag, compress=not args.no_compress, keep_backup=not args.no_backup)
    for topic in sorted(rep.counts.keys() | rep.lost.keys()):
        lost = rep.lost.get(topic, 0)
        print(f"  {topic}: {rep.counts.get(topic, 0)}" + (f" ({lost} lost)" if lost else ""))
    for line in rep.damage:
        print(f"  damaged: {line}")
    n = sum(rep.counts.values())
    if rep.complete:
        state = "nothing was damaged"
    elif rep.lost:
        state = f"{sum(rep.lost.values())} messages lost"
    elif rep.damage:
        # The bag's own counts do not cover what the damaged ranges held.
        state = (f"{len(rep.damage)} damaged range(s) lost, listed above; how many messages "
                 "they held is not known")
    else:
        state = "every message the bag should hold was recovered"
    kept = (f"original kept in {rep.backup}" if rep.backup else "original deleted")
    print(f"{rep.path}: {n} messages recovered ({rep.storage}; {state}; a plain read of the "
          f"original gave {rep.plain}); {kept}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from twomass_bringup.replay import replay

    names = [n for part in args.estimators for n in part.split(",") if n]
    counts = replay(args.bag, args.out, names, model=args.model, preset=args.preset,
                    timeout=args.timeout, storage=args.storage)
    for topic in sorted(counts):
        print(f"  {topic}: {counts[topic]}")
    print(f"{args.out}: {sum(counts.values())} messages ({', '.join(names)} replayed on "
          f"{args.bag})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``bag`` group."""
    p = sub.add_parser("bag", help="inspect, export, record and replay bags")
    example(p, "twomass bag info run1 --json", "twomass bag export run1 --csv run1.csv",
            "twomass bag record -o run4          # while a graph runs; Ctrl-C ends it",
            "twomass bag play run1 --clock", "twomass bag repair run4")
    bag = p.add_subparsers(dest="bag_command", metavar="BAGCOMMAND", required=True)
    im = bag.add_parser("import", help="a measured run from a CSV (header row) or MATLAB "
                        ".mat file into a run bag")
    im.add_argument("file", metavar="FILE", help="CSV with a header row, or .mat (v7)")
    im.add_argument("--out", required=True, metavar="BAG", help="new bag folder")
    im.add_argument("--time", default="t", metavar="COL", help="time column in s "
                    "(default t)")
    im.add_argument("--map", action="append", default=[], metavar="SIG=COL[,SIG=COL]",
                    help="columns of w1, w2, me (default: the names themselves) and "
                    "optional me_ref, w_ref, mL")
    im.add_argument("--scale", action="append", default=[], metavar="COL=FACTOR",
                    help="multiply a column by FACTOR first (repeatable; torques must end "
                    "in p.u.)")
    im.add_argument("--units", default="pu", metavar="UNIT", help="unit of the speed "
                    "columns: rpm, rad/s or pu (default pu)")
    im.add_argument("--w-nominal", type=float, default=None, metavar="W", help="nominal "
                    "speed in --units, for the per-unit conversion (rpm, rad/s)")
    im.add_argument("-s", "--storage", choices=("mcap", "sqlite3"), default="mcap")
    example(im, "twomass bag import run.csv --out lab1 --units rpm --w-nominal 1450",
            "twomass bag import run.mat --out lab2 --map w1=n_mot,w2=n_load,me=m_mot "
            "--scale m_mot=0.0125 --units rpm --w-nominal 1500")
    im.set_defaults(func=_import)

    e = bag.add_parser("export", help="write one CSV row per control sample")
    e.add_argument("bag", metavar="BAG")
    e.add_argument("--csv", required=True, metavar="OUT")
    e.add_argument("--force", action="store_true", help="replace an existing CSV file (never "
                   "a link or anything but a regular file)")
    example(e, "twomass bag export run1 --csv run1.csv   # t, w_ref, mL, w1, w2, ms, ...")
    e.set_defaults(func=_export)

    i = bag.add_parser("info", help="storage, duration, start/end, topics with types and counts")
    i.add_argument("bag", metavar="BAG")
    i.add_argument("--json", action="store_true", help="one JSON document (duration_s, topics…)")
    example(i, "twomass bag info run1", "twomass bag info run1 --json")
    i.set_defaults(func=_info)

    r = bag.add_parser("record", help="record topics of the running graph into a new bag")
    r.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record (default: all)")
    r.add_argument("-o", "--output", metavar="BAG", help="new bag folder (default: "
                   "twomass_<date>-<time>)")
    r.add_argument("-s", "--storage", choices=("mcap", "sqlite3"), default="mcap")
    r.add_argument("--no-compress", action="store_true", help="no zstd chunk compression")
    r.add_argument("--flush-period", type=float, default=None, metavar="S",
                   help="make data durable every S seconds (default 0.5: a kill loses < 1 s)")
    example(r, "twomass bag record -o run4                      # every topic; Ctrl-C ends it",
            "twomass bag record /twomass/measurement /twomass/state -o run5")
    r.set_defaults(func=_record)

    pl = bag.add_parser("play", help="publish a bag's messages with their original timing")
    pl.add_argument("bag", metavar="BAG")
    pl.add_argument("-r", "--rate", type=float, default=1.0, metavar="R",
                    help="speed factor (default 1 = real time)")
    pl.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                    help="skip the first S seconds of the bag")
    pl.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    pl.add_argument("-l", "--loop", action="store_true", help="play again and again")
    pl.add_argument("--clock", action="store_true", help="publish /clock from bag time")
    pl.add_argument("--wait", type=float, default=2.0, metavar="S", help="wait up to S "
                    "seconds for every topic to have a subscriber (default 2)")
    pl.add_argument("--paused", action="store_true", help="start paused (space or the "
                    "~/pause service resumes)")
    add_view_options(pl)
    example(pl, "twomass bag play run1 --clock        # /clock from bag time, real time",
            "twomass bag play run1 -r 0.5 --topics /twomass/measurement")
    pl.set_defaults(func=_play)

    rp = bag.add_parser("repair", help="rebuild a damaged bag (killed recorder, corrupt or cut "
                        "file, bad metadata.yaml) from every intact record")
    rp.add_argument("bag", metavar="BAG")
    rp.add_argument("--force", action="store_true", help="rebuild even if the bag opens")
    rp.add_argument("--no-compress", action="store_true", help="write MCAP chunks uncompressed")
    rp.add_argument("--no-backup", action="store_true", help="delete the damaged original "
                    "(only once the repaired bag holds what a plain read of it gives)")
    example(rp, "twomass bag repair run4             # the original is kept as a backup")
    rp.set_defaults(func=_repair)

    rr = bag.add_parser("replay", help="replay a run into estimator nodes and record their "
                        "estimates alongside (open-loop comparison)")
    rr.add_argument("bag", metavar="BAG")
    rr.add_argument("--estimators", nargs="+", required=True, metavar="NAME",
                    help="estimator names (space or comma separated)")
    rr.add_argument("--out", required=True, metavar="BAG2", help="new bag with the estimates")
    rr.add_argument("--model", default=None, metavar="FILE", help="model file for neural "
                    "estimators")
    rr.add_argument("--preset", default=None, help="plant preset the observers assume")
    rr.add_argument("--timeout", type=float, default=10.0, metavar="S",
                    help="give up when an estimator stays silent this long")
    rr.add_argument("-s", "--storage", choices=("mcap", "sqlite3"), default="mcap")
    example(rr, "twomass bag replay run1 --estimators nn_ff,kalman --out run1_est")
    rr.set_defaults(func=_replay)
