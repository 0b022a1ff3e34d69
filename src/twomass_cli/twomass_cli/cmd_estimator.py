"""``twomass estimator list|start|stop|reload`` and ``twomass use``, on a running graph."""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["register"]

DISCOVERY = 0.5  # s of discovery before looking at the graph (participants announce every 0.25 s)


@contextmanager
def _session(settle: bool = False, wait: float = DISCOVERY) -> Iterator[tuple[Any, Any]]:
    """A short-lived node of this process (``settle``: until the services are still).

    ``wait=0``: a verb aimed at one node (stop, reload) waits for that node itself. (``use``
    waits: its watch of the commands must have matched the controller before the switch.)
    """
    from twomass_nodes.session import services_view, session

    with session(wait, settle=services_view if settle else None) as (node, ex):
        yield node, ex


def _list(args: argparse.Namespace) -> int:
    from twomass_nodes import manage

    with _session(settle=True) as (node, ex):
        rows = manage.describe_all(node, ex)
    if args.json:
        print(json.dumps([r.as_json() for r in rows], indent=2))
        return 0
    if not rows:
        print("no estimators in the running graph")
        return 0
    head = ("NAME", "IMPLEMENTATION", "STATE", "MODEL", "SAMPLES", "FED BACK")
    table = [head] + [(r.name, r.implementation, r.state, r.model or "-",
                       "-" if r.samples is None else str(r.samples),
                       "yes" if r.fed_back else "no") for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    for row in table:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
    return 0


def _start(args: argparse.Namespace) -> int:
    from twomass_nodes.prestart import Starting, parse_params

    params = parse_params(args.param)
    # Refused at once, before the session; else its process imports while this one
    # imports its own ROS code and finds the run.
    with Starting(args.name, args.model) as starting:
        from twomass_nodes import verbs

        with _session() as (node, ex):
            print(verbs.start(node, ex, args.name, params=params, timeout=args.timeout,
                              starting=starting))
    return 0


def _stop(args: argparse.Namespace) -> int:
    from twomass_nodes import verbs

    with _session(wait=0.0) as (node, ex):
        print(verbs.stop(node, ex, args.name))
    return 0


def _reload(args: argparse.Namespace) -> int:
    from twomass_nodes import verbs
    from twomass_nodes.prestart import check_model

    check_model(args.model)  # before the session: refused at once
    with _session(wait=0.0) as (node, ex):
        print(verbs.reload(node, ex, args.name, args.model))
    return 0


def _use(args: argparse.Namespace) -> int:
    from twomass_nodes import verbs

    with _session() as (node, ex):
        print(verbs.use(node, ex, args.name, timeout=args.timeout))
    return 0


EXAMPLES = """examples (on a graph started with 'twomass launch --keep-running'):
  twomass estimator list
  twomass estimator start kalman
  twomass estimator start nn_ff --model my_models/        # a folder with nn_ff_w2.json, ..._ms.json
  twomass use kalman
  twomass estimator reload nn_ff --model retrained/
  twomass estimator stop kalman
"""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``estimator`` (list, start, stop, reload) and ``use``."""
    fmt = argparse.RawDescriptionHelpFormatter
    p = sub.add_parser("estimator", help="estimators of a running graph: list, start, stop, "
                       "reload", epilog=EXAMPLES, formatter_class=fmt)
    verbs = p.add_subparsers(dest="verb", metavar="VERB", required=True)
    q = verbs.add_parser("list", help="name, implementation, lifecycle state, model, samples, "
                         "fed back", epilog="example:\n  twomass estimator list --json",
                         formatter_class=fmt)
    q.add_argument("--json", action="store_true", help="one JSON record per estimator")
    q.set_defaults(func=_list)
    q = verbs.add_parser("start", help="start an estimator node into the running graph",
                         epilog="example:\n  twomass estimator start kalman -p q_mL:=0.05",
                         formatter_class=fmt)
    q.add_argument("name", help="registered estimator name (twomass bench estimators lists)")
    q.add_argument("--model", help="model file or folder (default: the one for the preset)")
    q.add_argument("-p", dest="param", action="append", default=[], metavar="KEY:=VALUE",
                   help="a parameter of the node (repeatable)")
    q.add_argument("--timeout", type=float, default=20.0,
                   help="seconds to wait for the first estimate (default 20)")
    q.set_defaults(func=_start)
    q = verbs.add_parser("stop", help="stop an estimator (the controller leaves it first)",
                         epilog="example:\n  twomass estimator stop kalman",
                         formatter_class=fmt)
    q.add_argument("name")
    q.set_defaults(func=_stop)
    q = verbs.add_parser("reload", help="replace an estimator's model through a lifecycle "
                         "cycle", epilog="example:\n  twomass estimator reload nn_ff "
                         "--model retrained/", formatter_class=fmt)
    q.add_argument("name")
    q.add_argument("--model", required=True, help="the new model file or folder")
    q.set_defaults(func=_reload)
    p = sub.add_parser("use", help="feed an estimator back (the controller's feedback)",
                       epilog="examples:\n  twomass use kalman\n  twomass use none    # "
                       "classical PI\n  twomass use true    # the plant's true state",
                       formatter_class=fmt)
    p.add_argument("name", help="true, none or the name of a running estimator")
    p.add_argument("--timeout", type=float, default=20.0,
                   help="seconds to wait for the first command that uses it (default 20)")
    p.set_defaults(func=_use)
