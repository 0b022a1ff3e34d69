"""The stability criterion of the robustness sweep, on tables made to pass or fail it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twomass_sim.experiment import robustness_plan, stable


def table(n: int, *, speed_error: float = 0.0, ms_wave: float = 0.0) -> dict[str, np.ndarray]:
    """A recorded closed-loop table: w_ref -0.5 held, w2 off by ``speed_error``, ms waving."""
    t = np.arange(n) * 1e-3
    w_ref = np.full(n, -0.5)
    return {"t": t, "w_ref": w_ref, "w1": w_ref.copy(), "w2": w_ref + speed_error,
            "ms": 0.05 + ms_wave * np.sin(2 * np.pi * 10 * t), "me": np.zeros(n),
            "kalman.w2": w_ref.copy(), "kalman.ms": np.zeros(n)}


def test_stable_needs_every_sample_finite_a_small_error_and_no_ringing(tmp_path: Path) -> None:
    """Settled passes; a short run, a NaN, a 0.03 p.u. error or ms ringing 0.02 p.u. fail."""
    pt = robustness_plan(tmp_path, factors=(1.0,), estimators=("kalman",), duration=2.0)[0]
    run = pt.closed[0]
    n = 2000
    assert stable(run, table(n, speed_error=1e-4, ms_wave=3e-4))
    assert not stable(run, table(n - 1))
    bad = table(n)
    bad["kalman.ms"][10] = np.nan
    assert not stable(run, bad)
    assert not stable(run, table(n, speed_error=0.03))
    assert not stable(run, table(n, ms_wave=0.02))
