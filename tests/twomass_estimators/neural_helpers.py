"""Short simulated runs for the neural-estimator tests (written in-process, no CLI)."""

from __future__ import annotations

from pathlib import Path

from twomass_sim import simulate
from twomass_sim.runconfig import resolve

# A 1.5 s run with a reversal and a load step: short, but it exercises every regime.
SHORT_YAML = """\
name: short
duration: 1.5
w_ref: {interp: linear, points: [[0, 0], [0.05, 0], [0.25, 0.5], [0.8, 0.5], [0.9, -0.4]]}
mL: {interp: step, points: [[0, 0], [0.5, 0.3], [1.2, -0.2]]}
"""


def make_bag(folder: Path, *, scenario: str = "short", preset: str = "clean",
             name: str = "run") -> Path:
    """Simulate ``scenario`` (a built-in name or 'short') with true feedback into a bag."""
    if scenario == "short":
        yml = folder / "short.yaml"
        yml.write_text(SHORT_YAML)
        scenario = str(yml)
    cfg = resolve(scenario=scenario, plant=preset, feedback="true")
    out = folder / name
    simulate.write_run(out, cfg, simulate.run(cfg).result)
    return out
