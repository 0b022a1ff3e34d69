"""nn_plus fed back: the closed loops of Figs. 8 and 10 as with the true state, calm torque.

On ``closed_loop``, ``rig_02`` and ``rig_04`` (rig preset, offline), the ITAE and the
torsion RMS with nn_plus fed back are within 3 % of those with the true w2 and ms fed
back, and at constant speed (``closed_loop``, t = 1.5-1.75 s: w_ref 0.5, load on) the
torque command spreads no more than with the nominal rig networks fed back.
"""

from __future__ import annotations

import numpy as np
import pytest

from twomass_sim import simulate
from twomass_sim.performance import performance
from twomass_sim.runconfig import resolve


def _run(scenario: str, feedback: str) -> tuple[dict[str, float], float]:
    cfg = resolve(scenario=scenario, plant="rig", feedback=feedback)
    res = simulate.run(cfg).result
    assert res.error == "" and res.n == cfg.scenario.n_samples(cfg.plant.Ts)
    Ts = cfg.plant.Ts
    _, mLa, mLp = cfg.scenario.samples(Ts)
    changes = np.flatnonzero(np.diff(mLa + mLp) != 0) + 1
    w2, ms = res.state[:, 1], res.state[:, 2]
    perf = performance(res.w_ref, w2, ms, Ts, changes)
    t = np.arange(res.n) * Ts
    steady = (t >= 1.5) & (t < 1.75)
    return perf, float(np.std(res.command[steady, 0]))  # me_ref, the torque command


@pytest.mark.parametrize("scenario", ["closed_loop", "rig_02", "rig_04"])
def test_nn_plus_fed_back_is_within_3_percent_of_true_feedback(scenario: str) -> None:
    """ITAE and torsion RMS within 3 % of true feedback."""
    true, _ = _run(scenario, "true")
    plus, _ = _run(scenario, "nn_plus")
    for k in ("itae", "torsion_rms"):
        assert abs(plus[k] / true[k] - 1.0) <= 0.03, (k, plus[k], true[k])


def test_nn_plus_fed_back_keeps_the_torque_calm() -> None:
    """The torque command's spread at constant speed: no more than with nn_ff or nn_cf."""
    _, plus = _run("closed_loop", "nn_plus")
    nominal = min(_run("closed_loop", n)[1] for n in ("nn_ff", "nn_cf"))
    assert plus <= nominal, (plus, nominal)
