"""``twomass identify``: the plant of eqs. 1-4 from a measured run, as a ``plant:`` file."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from twomass_cli.examples import example

__all__ = ["register"]

UNITS = {"T1": "s", "T2": "s", "Tc": "s", "Tm": "s", "eps": "p.u.", "mf1_c": "p.u.",
         "mf2_c": "p.u.", "mf1_v": "p.u.", "mf2_v": "p.u."}


def _plant_yaml(plant: dict[str, float], header: str) -> str:
    """The plant section, and the controller's design (eqs. 5-8) from the same constants."""
    import yaml

    design = {k: plant[k] for k in ("T1", "T2", "Tc")}
    return header + yaml.safe_dump({"plant": plant, "controller": design}, sort_keys=False)


def _table(res: Any) -> str:
    lines = [f"{'parameter':10s} {'value':>12s} {'95 % interval':>14s}  unit"]
    for k, v in res.values.items():
        ci = res.ci95.get(k)
        text = "+-" + format(ci, ".2g") if ci is not None else "(see below)"
        lines.append(f"{k:10s} {v:12.6g} {text:>14s}  {UNITS.get(k, '')}")
    for k in ("mf_c", "mf_v"):
        if k in res.ci95:
            lines.append(f"{k:10s} {'(sum)':>12s} {'+-' + format(res.ci95[k], '.2g'):>14s}  "
                         "p.u., both sides together")
    for k, why in res.kept.items():
        state = "split" if k in res.values else "kept"
        lines.append(f"{k:10s} {state:>12s} {'(prior)':>14s}  {why}")
    lines.append(f"resonance      {res.resonance_hz:8.3f} Hz ({res.resonance_hz * 6.283185:.2f}"
                 f" 1/s), anti-resonance {res.antiresonance_hz:.3f} Hz "
                 f"({res.antiresonance_hz * 6.283185:.2f} 1/s); measured response peaks "
                 f"near {res.measured_hz['resonance']:.2f} / "
                 f"{res.measured_hz['antiresonance']:.2f} Hz")
    fits = ", ".join(f"{k} {v:.2f} %" for k, v in res.fits.items())
    lines.append(f"fit (NRMSE, as MATLAB compare) on {res.validation}: {fits}")
    return "\n".join(lines)


def _identify(args: argparse.Namespace) -> int:
    from twomass_common.config import load_yaml_mapping, override
    from twomass_common.errors import ConfigError
    from twomass_common.files import check_output, write_text
    from twomass_plant.params import preset
    from twomass_sim.identify import data
    from twomass_sim.identify.report import plot_bode, plot_fit
    from twomass_sim.identify.run import identify

    out = check_output(args.out, "output file", force=args.force)  # before the work
    prior = preset(args.plant)
    if args.prior:
        prior = override(prior, load_yaml_mapping(args.prior, "prior file").get("plant", {}),
                         "plant")
    rec = data.load(args.bag)
    val = data.load(args.validate) if args.validate else None
    res = identify(rec, prior, validate=val)
    header = (f"# identified by twomass identify from {args.bag}; fit on {res.validation}: "
              + ", ".join(f"{k} {v:.2f} %" for k, v in res.fits.items()) + "\n")
    write_text(out, _plant_yaml(res.plant_section(), header), "output file", force=args.force)
    files = [str(out)]
    if args.report:
        d = Path(args.report)
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"report folder '{d}': cannot create ({exc.strerror})") from None
        files.append(str(plot_bode(res.frf, d)))
        files.append(str(plot_fit(res.val_t, res.val_meas, res.val_sim, res.fits, d,
                                  f"validation on {res.validation}")))
    if args.json:
        print(json.dumps({**res.to_json(), "files": files}, indent=1))
    else:
        print(_table(res))
        print(f"wrote {', '.join(files)} ({res.seconds:.1f} s); use it with "
              f"--params {out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``identify``."""
    p = sub.add_parser("identify", help="estimate the plant (T1, T2, Tc, backlash, friction, "
                       "Tm) from a measured run and write its plant: section")
    p.add_argument("--bag", required=True, metavar="BAG", help="record (bag import, or a "
                   "simulated or recorded run); the ident scenario excites what is needed")
    p.add_argument("--out", required=True, metavar="PLANT.yaml", help="plant: section to "
                   "write (read by --params); a new file unless --force")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--validate", metavar="BAG2", help="record to check the fit on (default: "
                   "the last 30 %% of --bag, held out)")
    p.add_argument("--report", metavar="DIR", help="draw bode.png (measured vs model) and "
                   "fit.png (time domain) into DIR")
    p.add_argument("--plant", default="rig", metavar="PRESET", help="prior: what cannot be "
                   "identified keeps this preset's value (default rig)")
    p.add_argument("--prior", metavar="FILE", help="YAML file whose plant: section "
                   "overrides the prior")
    p.add_argument("--json", action="store_true", help="one JSON document")
    example(p, "twomass identify --bag lab1 --out lab1_plant.yaml --report lab1_report/",
            "twomass identify --bag lab1 --validate lab2 --out plant.yaml --json",
            "twomass simulate --scenario closed_loop --params lab1_plant.yaml --out check")
    p.set_defaults(func=_identify)
