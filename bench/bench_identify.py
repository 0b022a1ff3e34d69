"""Identification against a rig model that is not the project's kernel: the target table.

For each test plant of ``tests/twomass_sim/rigmodel.py`` (dopri5, Stribeck friction,
converter dead time, its own PI, 36000 ppr, torque noise): a 10 s ident record and an
unseen 10 s validation profile are written as CSV (rpm), brought in with ``twomass bag
import``, and ``twomass identify --validate`` is timed. Prints the errors against the
targets: T1, T2, Tc within 3 %, resonance within 1.5 %, backlash and friction within
25 % or 0.005 p.u., fit >= 95 % on w1 and w2, identify under 30 s.

    python bench/bench_identify.py [--seconds 10] [--plants light_load,stiff]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.twomass_sim.rigmodel import PLANTS, RigPlant, record, write_csv  # noqa: E402

TWOMASS = str(Path(sys.executable).parent / "twomass")
PAIRS = (("T1", "T1"), ("T2", "T2"), ("Tc", "Tc"), ("eps", "eps"), ("mf1_c", "Fc1"),
         ("mf1_v", "Fv1"), ("mf2_c", "Fc2"), ("mf2_v", "Fv2"))


def _bag(d: Path, name: str, p: RigPlant, seconds: float, seed: int) -> Path:
    csv = d / f"{name}.csv"
    write_csv(str(csv), record(p, seconds, seed=seed), p)
    bag = d / name
    subprocess.run([TWOMASS, "bag", "import", str(csv), "--out", str(bag), "--map",
                    "w1=n_mot,w2=n_load,me=m_mot,me_ref=m_ref", "--units", "rpm",
                    "--w-nominal", f"{p.w_N * 30 / math.pi:.9g}"], check=True,
                   capture_output=True)
    return bag


def check(p: RigPlant, est: dict[str, float]) -> dict[str, tuple[float, bool]]:
    """Error of each parameter and whether it meets its target."""
    out: dict[str, tuple[float, bool]] = {}
    for ours, theirs in PAIRS:
        true, got = getattr(p, theirs), est[ours]
        rel = abs(got - true) / true
        if ours in ("T1", "T2", "Tc"):
            out[ours] = (100 * rel, rel <= 0.03)
        else:
            out[ours] = (100 * rel, rel <= 0.25 or abs(got - true) <= 0.005)
    w = math.sqrt((est["T1"] + est["T2"]) / (est["T1"] * est["T2"] * est["Tc"]))
    rel = abs(w - p.resonance) / p.resonance
    out["resonance"] = (100 * rel, rel <= 0.015)
    return out


def main() -> int:
    """Run every plant and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--plants", default=",".join(p.name for p in PLANTS))
    args = ap.parse_args()
    chosen = [p for p in PLANTS if p.name in args.plants.split(",")]
    ok_all = True
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for p in chosen:
            d = Path(tmp) / p.name
            d.mkdir()
            ident = _bag(d, "ident", p, args.seconds, seed=5)
            val = _bag(d, "unseen", p, args.seconds, seed=7)
            t0 = time.perf_counter()
            proc = subprocess.run([TWOMASS, "identify", "--bag", str(ident), "--validate",
                                   str(val), "--out", str(d / "plant.yaml"), "--json"],
                                  check=True, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            res = json.loads(proc.stdout)
            est = {k: v["value"] for k, v in res["parameters"].items()}
            errs = check(p, est)
            fits = res["fit_percent"]
            ok = (all(g for _, g in errs.values()) and min(fits.values()) >= 95.0
                  and wall < 30.0)
            ok_all &= ok
            rows.append((p.name, errs, fits, wall, res["seconds"], ok))
    head = ("plant", "T1", "T2", "Tc", "res.", "eps", "mf1_c", "mf1_v", "mf2_c", "mf2_v",
            "fit w1", "fit w2", "wall s", "ok")
    print(" | ".join(head))
    for name, errs, fits, wall, inner, ok in rows:
        cells = [name] + [f"{errs[k][0]:.2f}%{'' if errs[k][1] else '!'}" for k in (
            "T1", "T2", "Tc", "resonance", "eps", "mf1_c", "mf1_v", "mf2_c", "mf2_v")]
        cells += [f"{fits['w1']:.2f}", f"{fits['w2']:.2f}", f"{wall:.1f} ({inner:.1f})",
                  "yes" if ok else "NO"]
        print(" | ".join(cells))
    print("errors relative to the rig model's values; '!' misses its target (friction and "
          "backlash also pass within 0.005 p.u.); wall: the identify command, (its fit)")
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
