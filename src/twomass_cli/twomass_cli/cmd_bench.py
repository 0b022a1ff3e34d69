"""``twomass bench``: speed measurements; ``bench estimators`` times every estimator's step."""

from __future__ import annotations

import argparse
import gc
import json
import time
from typing import Any

import numpy as np

from twomass_cli.examples import example

__all__ = ["bench_estimators", "format_table", "recorded_inputs", "register"]

REFERENCE = "kalman"  # what the ratios are taken against (the paper's comparison)


def recorded_inputs(preset: str, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Measured w1, me [p.u.] of a closed-loop run (testing profile, true feedback)."""
    from twomass_common import scenarios
    from twomass_control.controller import ControllerParams, SpeedController
    from twomass_plant.params import preset as plant_preset
    from twomass_plant.plant import Plant

    p = plant_preset(preset)
    w_ref, mLa, mLp = scenarios.load("testing").samples(p.Ts)
    n = min(samples, w_ref.size)
    plant, ctrl = Plant(p), SpeedController(ControllerParams(Ts=p.Ts))
    w1 = np.empty(n)
    me = np.empty(n)
    for k in range(n):
        m = plant.outputs(mLa[k], mLp[k])
        w1[k], me[k] = m.w1, m.me
        s = plant.state
        plant.advance(ctrl.step(float(w_ref[k]), m.w1, float(s[1]), float(s[2])),
                      mLa[k], mLp[k])
    return w1, me


def _time_steps(est: Any, w1: list[float], me: list[float]) -> float:
    """Wall time [s] of one pass of ``est.step`` over the samples, nothing else in the loop."""
    est.reset()
    step = est.step
    t0 = time.perf_counter_ns()
    for a, b in zip(w1, me, strict=True):
        step(a, b)
    return (time.perf_counter_ns() - t0) * 1e-9


def bench_estimators(names: list[str] | None = None, *, preset: str = "rig",
                     samples: int = 5000, repeats: int = 7) -> dict[str, dict[str, Any]]:
    """Per-sample step time [us] of each estimator: best of ``repeats`` interleaved passes.

    Every estimator steps over the same recorded inputs, one after the other within
    each repeat, so load from elsewhere on the machine hits all of them alike; the
    best pass is the compute cost with the least interference. Estimators that cannot
    be created (e.g. a network without a trained model) are reported as skipped.
    """
    from twomass_common.errors import ConfigError, TwomassError
    from twomass_estimators import registry

    known = registry.available()
    for name in names or []:
        if name not in known:
            raise ConfigError(f"unknown estimator {name!r} (expected one of: "
                              f"{', '.join(known)})")
    w1_a, me_a = recorded_inputs(preset, samples)
    w1, me = [float(v) for v in w1_a], [float(v) for v in me_a]
    ests: dict[str, Any] = {}
    out: dict[str, dict[str, Any]] = {}
    for name in names if names is not None else known:
        try:
            ests[name] = registry.create(name, preset=preset)
        except TwomassError as exc:
            out[name] = {"skipped": str(exc)}
    best = dict.fromkeys(ests, float("inf"))
    for est in ests.values():  # warm-up: first-call costs (JIT, caches) are not the step's
        _time_steps(est, w1[:200], me[:200])
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            for name, est in ests.items():
                best[name] = min(best[name], _time_steps(est, w1, me))
    finally:
        if enabled:
            gc.enable()
    for name in ests:
        out[name] = {"us_per_sample": best[name] / len(w1) * 1e6}
    return out


def format_table(results: dict[str, dict[str, Any]], *, samples: int, preset: str) -> str:
    """The results as a table, with each estimator's cost relative to the Kalman filter."""
    ref = results.get(REFERENCE, {}).get("us_per_sample")
    lines = [f"per-sample step time, best of interleaved passes over {samples} samples "
             f"(preset {preset})",
             f"{'estimator':<14} {'us/sample':>10} {'kalman/this':>12}"]
    timed = {n: r for n, r in results.items() if "us_per_sample" in r}
    for name, r in sorted(timed.items(), key=lambda kv: kv[1]["us_per_sample"]):
        us = r["us_per_sample"]
        ratio = f"{ref / us:11.1f}x" if ref else f"{'-':>12}"
        lines.append(f"{name:<14} {us:10.2f} {ratio}")
    for name, r in results.items():
        if "skipped" in r:
            lines.append(f"{name:<14} skipped: {r['skipped']}")
    return "\n".join(lines)


def _run_estimators(args: argparse.Namespace) -> int:
    from twomass_common.errors import ConfigError

    names = None
    if args.estimators:
        names = [n.strip() for n in args.estimators.split(",") if n.strip()]
    if args.samples < 100:
        raise ConfigError(f"--samples {args.samples}: expected at least 100")
    if args.repeats < 1:
        raise ConfigError(f"--repeats {args.repeats}: expected at least 1")
    results = bench_estimators(names, preset=args.preset, samples=args.samples,
                               repeats=args.repeats)
    print(format_table(results, samples=args.samples, preset=args.preset))
    if args.json:
        from twomass_common.files import write_text

        timed = {n: r for n, r in results.items() if "us_per_sample" in r}
        write_text(args.json, json.dumps(timed, indent=2, sort_keys=True) + "\n",
                   "--json file", force=True)
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``bench`` group and its ``estimators`` subcommand."""
    p = sub.add_parser("bench", help="speed measurements")
    example(p, "twomass bench estimators")
    group = p.add_subparsers(dest="bench", metavar="WHAT", required=True)
    e = group.add_parser("estimators", help="per-sample compute time of every estimator")
    e.add_argument("--estimators", default="", metavar="NAMES",
                   help="comma-separated estimators (default: every registered one)")
    e.add_argument("--preset", default="rig", help="plant preset of the recorded inputs "
                   "and of the estimators (default: rig)")
    e.add_argument("--samples", type=int, default=5000, help="samples per pass "
                   "(default: 5000)")
    e.add_argument("--repeats", type=int, default=7, help="interleaved passes; the best "
                   "counts (default: 7)")
    e.add_argument("--json", metavar="OUT", help='write {NAME: {"us_per_sample": ..}} of '
                   'the timed estimators here')
    example(e, "twomass bench estimators",
            "twomass bench estimators --estimators nn_ff_opt,kalman --json bench.json")
    e.set_defaults(func=_run_estimators)
