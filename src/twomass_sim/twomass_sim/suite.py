"""``twomass evaluate --suite``: eq. 12 on ``testing`` and on every held-out profile.

Each profile (``twomass_common.heldout``) is simulated on the plant preset with the
true state fed back (as the training and testing runs are), and every estimator runs
open loop over its measured w1 and me, sample by sample, as ``twomass evaluate`` does
over a bag. The figure that says how well an estimator generalises is the ratio of its
worst eq. 12 over the held-out profiles to its own on ``testing``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from twomass_common.errors import ConfigError, ModelFileError
from twomass_common.heldout import HELD_OUT
from twomass_estimators import registry
from twomass_estimators.base import run_open_loop
from twomass_estimators.evaluation.metrics import eq12
from twomass_sim import simulate
from twomass_sim.cluster import Engine, Task
from twomass_sim.runconfig import RunConfig, resolve

__all__ = ["REFERENCE", "evaluate_suite", "format_suite", "profile_figures", "suite_configs"]

REFERENCE = "testing"  # the run every profile's figure is compared with
SIGNALS = ("w2", "ms")


def suite_configs(profiles: Sequence[str] | None = None, *, plant: str = "rig",
                  assignments: list[str] | None = None) -> dict[str, RunConfig]:
    """The runs of the suite, ``testing`` first; ``profiles`` picks held-out ones."""
    chosen = list(HELD_OUT) if profiles is None else list(dict.fromkeys(profiles))
    bad = [p for p in chosen if p not in HELD_OUT]
    if bad or not chosen:
        raise ConfigError(f"--profiles {','.join(bad) or '(none)'}: expected some of "
                          f"{', '.join(HELD_OUT)}")
    out = {REFERENCE: resolve(scenario=REFERENCE, plant=plant, assignments=assignments)}
    for name in chosen:
        out[name] = resolve(scenario=HELD_OUT[name].build(), plant=plant,
                            assignments=assignments)
    return out


def profile_figures(cfg: RunConfig, names: Sequence[str],
                    models: dict[str, str]) -> dict[str, dict[str, dict[str, float]]]:
    """Eq. 12 of each estimator on one profile (one task): {NAME: {w2: .., ms: ..}}."""
    res = simulate.run(cfg).result
    if res.error:
        raise ConfigError(f"profile {cfg.scenario.name}: {res.error}")
    n = res.n
    w1, me = res.meas[:n, 0], res.meas[:n, 2]
    truth = {"w2": res.state[:n, 1], "ms": res.state[:n, 2]}
    out: dict[str, dict[str, dict[str, float]]] = {}
    for name in names:
        est = registry.create(name, preset=cfg.preset, model=models.get(name))
        with np.errstate(all="ignore"):
            w2_hat, ms_hat = run_open_loop(est, w1, me)
        if not (np.all(np.isfinite(w2_hat)) and np.all(np.isfinite(ms_hat))):
            raise ModelFileError(f"estimator {name!r}: estimates that are not finite on "
                                 f"profile {cfg.scenario.name} (expected finite estimates)")
        out[name] = {s: eq12(truth[s], x) for s, x in zip(SIGNALS, (w2_hat, ms_hat),
                                                           strict=True)}
    return out


def evaluate_suite(names: Sequence[str] | None = None, *, plant: str = "rig",
                   profiles: Sequence[str] | None = None,
                   models: dict[str, str] | None = None,
                   assignments: list[str] | None = None,
                   engine: Engine | None = None) -> dict[str, Any]:
    """Eq. 12 of ``names`` (default: every available estimator) on the whole suite.

    Returns ``{"plant", "reference", "profiles": {P: {"what", "unseen", "estimators":
    {NAME: {"w2": eq12, "ms": eq12}}}}, "ratio": {NAME: {"w2", "ms", "worst_w2",
    "worst_ms"}}}``; the ratio is the worst held-out eq. 12 over the one on ``testing``.
    """
    avail = registry.available()
    chosen = list(dict.fromkeys(names)) if names else avail
    for n in chosen:
        if n not in avail:
            raise ConfigError(f"unknown estimator {n!r} (expected one of: {', '.join(avail)})")
    models = dict(models or {})
    for n in models:
        if n not in chosen:
            raise ConfigError(f"--model {n}=...: {n!r} is not an estimator of this "
                              f"evaluation (expected one of: {', '.join(chosen)})")
    cfgs = suite_configs(profiles, plant=plant, assignments=assignments)
    for n in chosen:  # a missing model is refused before any simulation runs
        registry.create(n, preset=plant, model=models.get(n))
    engine = engine or Engine()
    tasks = [Task(f"suite {p}", profile_figures, (cfg, chosen, models))
             for p, cfg in cfgs.items()]
    figures = dict(zip(cfgs, engine.run(tasks, "suite"), strict=True))
    out: dict[str, Any] = {"plant": plant, "reference": REFERENCE, "profiles": {}}
    for p, fig in figures.items():
        h = HELD_OUT.get(p)
        out["profiles"][p] = {"what": h.what if h else "the testing run of train-all",
                              "unseen": h.unseen if h else "", "estimators": fig}
    ratio: dict[str, dict[str, Any]] = {}
    held = [p for p in figures if p != REFERENCE]
    for n in chosen:
        r: dict[str, Any] = {}
        for s in SIGNALS:
            ref = figures[REFERENCE][n][s]["eq12_percent"]
            by_profile = {p: figures[p][n][s]["eq12_percent"] for p in held}
            worst = max(by_profile, key=by_profile.__getitem__)
            r[s] = figures[worst][n][s]["eq12_percent"] / ref if ref > 0 else None
            r[f"worst_{s}"] = worst
        ratio[n] = r
    out["ratio"] = ratio
    return out


def format_suite(result: dict[str, Any]) -> str:
    """The suite as a text table: eq. 12 w2 / ms per profile, and worst / testing."""
    profs = list(result["profiles"])
    names = list(result["ratio"])
    width = max(13, *(len(p) for p in profs))
    head = f"{'estimator':14s} " + " ".join(f"{p:>{width}s}" for p in profs) + \
        f" {'worst/testing':>{width}s}"
    lines = [f"eq. 12 w2 / ms [%], plant {result['plant']}, true feedback; each held-out "
             "profile and the testing run", head, "-" * len(head)]
    for n in names:
        cells = []
        for p in profs:
            f = result["profiles"][p]["estimators"][n]
            cells.append(f"{f['w2']['eq12_percent']:.3f} / {f['ms']['eq12_percent']:.3f}")
        r = result["ratio"][n]
        rr = " / ".join("-" if r[s] is None else f"{r[s]:.2f}" for s in SIGNALS)
        lines.append(f"{n:14s} " + " ".join(f"{c:>{width}s}" for c in cells) +
                     f" {rr:>{width}s}")
    return "\n".join(lines)
