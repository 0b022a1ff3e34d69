"""``twomass scenario``: write scenario files (a random profile, a held-out profile)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from twomass_cli.examples import example

if TYPE_CHECKING:
    from twomass_common.scenarios import Scenario

__all__ = ["register"]


def _seed(text: str | None) -> int:
    from twomass_common.errors import ConfigError

    if text is None:
        raise ConfigError("--seed: missing (expected --seed S, an integer >= 0)")
    try:
        seed = int(text.strip())
    except ValueError:
        raise ConfigError(f"--seed {text!r}: expected an integer >= 0") from None
    if seed < 0 or seed >= 2 ** 63:
        raise ConfigError(f"--seed {text!r}: expected an integer from 0 to 2**63 - 1")
    return seed


def _names(text: str | None, option: str, allowed: tuple[str, ...]) -> tuple[str, ...] | None:
    from twomass_common.errors import ConfigError

    if text is None:
        return None
    out = tuple(dict.fromkeys(x.strip() for x in text.split(",") if x.strip()))
    bad = [x for x in out if x not in allowed]
    if bad or not out:
        raise ConfigError(f"{option} {text!r}: expected some of {', '.join(allowed)}, "
                          "comma-separated")
    return out


def _duration(text: str | None) -> float | None:
    import math

    from twomass_common.errors import ConfigError

    if text is None:
        return None
    try:
        d = float(text)
    except ValueError:
        raise ConfigError(f"--duration {text!r}: expected a number of seconds") from None
    if not (math.isfinite(d) and 1.0 <= d <= 600.0):
        raise ConfigError(f"--duration {text!r}: expected 1 to 600 s")
    return d


def _write(scen: Scenario, out: str | None, force: bool) -> str:
    import yaml

    from twomass_common.errors import ConfigError
    from twomass_common.files import check_output, write_text

    if not out:
        raise ConfigError("--out: missing (expected --out FILE.yaml)")
    if not out.endswith((".yaml", ".yml")):
        raise ConfigError(f"--out {out!r}: expected a file name ending in .yaml or .yml "
                          "(the scenario loader reads those)")
    check_output(out, "scenario file", force=force)
    text = yaml.safe_dump(scen.to_dict(), sort_keys=False, width=100, default_flow_style=None)
    write_text(out, text, "scenario file", force=force)
    return out


def _random(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from twomass_common import profiles

    seed = _seed(args.seed)
    spec = profiles.ProfileSpec()
    kinds = _names(args.kinds, "--kinds", profiles.KINDS)
    loads = _names(args.loads, "--loads", profiles.LOADS)
    duration = _duration(args.duration)
    if kinds is not None:
        spec = replace(spec, kinds=kinds)
    if loads is not None:
        spec = replace(spec, loads=loads)
    if duration is not None:
        spec = replace(spec, duration=duration)
    spec.check()
    prof = profiles.draw(seed, spec)
    out = _write(prof.scenario, args.out, args.force)
    w0, xi = prof.tuning
    counts = {k: prof.segments.count(k) for k in dict.fromkeys(prof.segments)}
    print(f"{out}: {prof.scenario.name}, {prof.scenario.duration:g} s, "
          + ", ".join(f"{n} {k}" for k, n in counts.items())
          + f"; {prof.load} load; w0 = {w0:g}, xi = {xi:g}")
    return 0


def _heldout(args: argparse.Namespace) -> int:
    from twomass_common.errors import ConfigError
    from twomass_common.heldout import HELD_OUT

    if args.name not in HELD_OUT:
        raise ConfigError(f"held-out profile {args.name!r}: expected one of "
                          f"{', '.join(HELD_OUT)}")
    h = HELD_OUT[args.name]
    out = _write(h.build(), args.out, args.force)
    print(f"{out}: {h.what} (unseen in training: {h.unseen})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``scenario`` group: ``random`` and ``heldout``."""
    p = sub.add_parser("scenario", help="write scenario files: random excitation profiles, "
                       "the held-out suite")
    example(p, "twomass scenario random --seed 3 --out r3.yaml",
            "twomass scenario heldout triangle --out tri.yaml")
    group = p.add_subparsers(dest="scenario_command", metavar="WHAT", required=True)
    r = group.add_parser("random", help="a seeded random profile: steps, ramps, triangle "
                         "waves, low-speed holds, reversals; active or passive load; one "
                         "of several controller tunings")
    r.add_argument("--seed", metavar="S", help="seed of the draw (an integer >= 0; the same "
                   "seed gives the same file on every machine)")
    r.add_argument("--out", metavar="FILE.yaml", help="scenario file to write")
    r.add_argument("--kinds", metavar="KINDS", help="reference segments to draw from "
                   "(default: step,ramp,reversal,triangle,low_hold)")
    r.add_argument("--loads", metavar="LOADS", help="load kinds to draw from (default: "
                   "active,passive)")
    r.add_argument("--duration", metavar="S", help="length of the run [s] (default: 10)")
    r.add_argument("--force", action="store_true", help="replace an existing FILE (never a "
                   "link or anything but a regular file)")
    example(r, "twomass scenario random --seed 3 --out r3.yaml",
            "twomass simulate --scenario r3.yaml --plant rig --estimators kalman --out run_r3",
            "twomass scenario random --seed 4 --kinds triangle,low_hold --loads passive "
            "--out r4.yaml")
    r.set_defaults(func=_random)
    h = group.add_parser("heldout", help="one profile of the held-out suite of "
                         "`twomass evaluate --suite`")
    h.add_argument("name", help="triangle, low_speed, passive_w30, chirp or load_wave")
    h.add_argument("--out", metavar="FILE.yaml", help="scenario file to write")
    h.add_argument("--force", action="store_true", help="replace an existing FILE")
    example(h, "twomass scenario heldout low_speed --out low.yaml")
    h.set_defaults(func=_heldout)
