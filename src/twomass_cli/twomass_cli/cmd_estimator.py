"""``twomass estimator list|start|stop|reload`` and ``twomass use``, on a running graph."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from twomass_common.errors import ConfigError

__all__ = ["register"]

DISCOVERY = 1.0  # s of discovery before looking at the graph


@contextmanager
def _session(settle: bool = False) -> Iterator[tuple[Any, Any]]:
    """A short-lived node of this process (``settle``: until the services are still)."""
    from twomass_nodes.session import services_view, session

    with session(DISCOVERY, settle=services_view if settle else None) as (node, ex):
        yield node, ex


def _parse_params(items: list[str]) -> list[tuple[str, str]]:
    out = []
    for item in items:
        key, sep, value = item.partition(":=")
        if not sep or not key:
            raise ConfigError(f"-p {item!r}: expected KEY:=VALUE")
        out.append((key, value))
    return out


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


def _end(proc: subprocess.Popen[bytes]) -> None:
    """Stop a started estimator process: SIGTERM, then SIGKILL after 3 s."""
    proc.terminate()
    try:
        proc.wait(3.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _start(args: argparse.Namespace) -> int:
    from twomass_estimators import registry
    from twomass_nodes import locks, manage

    if args.name not in registry.available():
        raise ConfigError(f"unknown estimator {args.name!r} (expected one of: "
                          f"{', '.join(registry.available())})")
    model = str(Path(args.model).resolve()) if args.model else None
    if model is not None and not Path(model).exists():
        raise ConfigError(f"model '{args.model}' not found (expected a model file or folder)")
    params = _parse_params(args.param)
    # Refused at once when this machine already runs (or is starting) one of that name.
    lock = locks.estimator_lock(os.environ.get("ROS_DOMAIN_ID", "0"), args.name)
    try:
        with _session() as (node, ex):
            info = manage.run_info(node, ex)
            fqn = "/" + manage.node_name_of(args.name)
            taken = {n for n, _ in node.get_node_names_and_namespaces()}
            if manage.node_name_of(args.name) in taken and manage.answers(node, ex, fqn):
                raise ConfigError(f"estimator {args.name} runs already (node {fqn}): "
                                  f"'twomass estimator reload {args.name} --model FILE' "
                                  "replaces its model")
            log = Path(tempfile.gettempdir()) / f"twomass-estimator-{args.name}-{os.getpid()}.log"
            t0 = time.monotonic()
            proc = manage.start_process(args.name, info, model=model, params=params, log=log,
                                        lock=lock)
            try:
                stamp = manage.wait_for_estimate(node, ex, args.name, proc, args.timeout)
            except BaseException:  # a timeout, Ctrl-C: nothing half-started stays running
                _end(proc)
                raise
            finally:
                manage.restore_priority(proc)
    finally:
        if lock is not None:
            os.close(lock)
    if stamp is None:
        proc.wait()
        tail = " | ".join(ln for ln in log.read_text(errors="replace").splitlines()
                          if ln.strip())[-400:]
        raise ConfigError(f"estimator {args.name} ended ({proc.returncode}) before its "
                          f"first estimate: {tail}")
    print(f"started {args.name} (node /{manage.node_name_of(args.name)}, pid {proc.pid}, "
          f"log {log}): first estimate at t = {stamp:.3f} s, {time.monotonic() - t0:.2f} s "
          "after start")
    return 0


def _stop(args: argparse.Namespace) -> int:
    from twomass_nodes import manage
    from twomass_nodes.paramclient import get_parameters

    with _session() as (node, ex):
        fqn = manage.find(node, ex, args.name)
        ctrl = manage.controller_fqn(node, ex)
        cur = get_parameters(node, ex, ctrl, ["feedback", "feedback_fallback"])
        if cur["feedback"] == args.name:
            # Make before break: the controller leaves the estimator before it goes.
            fallback = str(cur["feedback_fallback"])
            if fallback == args.name:
                fallback = "none"
            t = manage.use(node, ex, fallback)
            print(f"feedback {args.name} -> {fallback} from t = {t:.3f} s")
        state = manage.state_of(node, ex, fqn)
        if state == "active":
            manage.change_state(node, ex, fqn, "deactivate")
        ok = manage.change_state(node, ex, fqn, "shutdown")
    if not ok:
        raise ConfigError(f"{fqn} refused to shut down (state {state})")
    print(f"stopped {args.name} ({fqn})")
    return 0


def _reload(args: argparse.Namespace) -> int:
    from twomass_nodes import manage
    from twomass_nodes.paramclient import get_parameters, set_parameter

    model = Path(args.model).resolve()
    if not model.exists():
        raise ConfigError(f"model '{args.model}' not found (expected a model file or folder)")
    with _session() as (node, ex):
        fqn = manage.find(node, ex, args.name)
        old = str(get_parameters(node, ex, fqn, ["model"])["model"])
        t0 = time.monotonic()
        set_parameter(node, ex, fqn, "model", str(model))
        if manage.state_of(node, ex, fqn) == "active":
            manage.change_state(node, ex, fqn, "deactivate")
        manage.change_state(node, ex, fqn, "cleanup")
        if not manage.change_state(node, ex, fqn, "configure"):
            why = manage.describe(node, ex, fqn).get("last_error", "configure failed")
            # Put the running model back: a bad file must not cost the estimator.
            set_parameter(node, ex, fqn, "model", old or '""')
            manage.change_state(node, ex, fqn, "configure")
            manage.change_state(node, ex, fqn, "activate")
            raise ConfigError(f"{args.name}: model '{args.model}' refused ({why}); the "
                              "previous model runs on")
        manage.change_state(node, ex, fqn, "activate")
        took = time.monotonic() - t0
    print(f"reloaded {args.name} with {model} ({took:.2f} s)")
    return 0


def _use(args: argparse.Namespace) -> int:
    from twomass_nodes import manage

    with _session() as (node, ex):
        t = manage.use(node, ex, args.name, timeout=args.timeout)
    print(f"feedback {args.name} from t = {t:.3f} s")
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
