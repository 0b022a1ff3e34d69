"""Speed of the offline simulator: the core alone and ``twomass simulate`` end to end.

Prints real-time factors; run with ``.venv/bin/python bench/bench_simulate.py``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from twomass_control.controller import SpeedController
from twomass_plant import Plant
from twomass_sim.loop import run_loop
from twomass_sim.runconfig import resolve


def core_factor(scenario: str, preset: str, repeats: int = 5) -> tuple[float, float]:
    """Best real-time factor of plant substeps + controller, no I/O; returns (factor, s)."""
    cfg = resolve(scenario=scenario, plant=preset)
    w_ref, mLa, mLp = cfg.scenario.samples(cfg.plant.Ts)
    best = float("inf")
    for _ in range(repeats):
        plant, ctrl = Plant(cfg.plant), SpeedController(cfg.controller)
        t0 = time.perf_counter()
        run_loop(plant, ctrl, w_ref, mLa, mLp, feedback="true", estimators=[])
        best = min(best, time.perf_counter() - t0)
    return cfg.scenario.duration / best, best


def end_to_end_factor(scenario: str, preset: str, repeats: int = 3) -> tuple[float, float]:
    """Best real-time factor of the whole ``twomass simulate`` process, bag included."""
    exe = str(Path(sys.executable).parent / "twomass")
    duration = resolve(scenario=scenario, plant=preset).scenario.duration
    best = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            out = Path(tmp) / f"run{i}"
            t0 = time.perf_counter()
            subprocess.run([exe, "simulate", "--scenario", scenario, "--plant", preset,
                            "--out", str(out)], check=True, capture_output=True)
            best = min(best, time.perf_counter() - t0)
            shutil.rmtree(out)
    return duration / best, best


def main() -> None:
    """Print the figures of the simulator."""
    cfg = resolve(scenario="testing", plant="rig")
    print(f"plant substep: Ts/{cfg.plant.substeps} = {cfg.plant.Ts / cfg.plant.substeps * 1e6:.0f}"
          " us (RK4)")
    for scen in ("testing", "training"):
        f, s = core_factor(scen, "rig")
        print(f"core      {scen:9s} rig: {f:8.0f}x real time ({s * 1e3:.1f} ms)")
    for scen in ("testing", "training"):
        f, s = end_to_end_factor(scen, "rig")
        print(f"simulate  {scen:9s} rig: {f:8.1f}x real time ({s:.2f} s, process and bag)")


if __name__ == "__main__":
    main()
