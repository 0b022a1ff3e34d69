"""The held-out suite: its profiles build and load, and training never draws their kinds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import yaml

from twomass_common import scenarios
from twomass_common.heldout import HELD_OUT, names
from twomass_common.profiles import draw


@pytest.mark.parametrize("name", names())
def test_held_out_profile_builds_and_loads(name: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Each profile is a scenario of a few seconds that round-trips through YAML."""
    scen = HELD_OUT[name].build()
    assert 4.0 <= scen.duration <= 10.0
    f = tmp_path / f"{name}.yaml"
    f.write_text(yaml.safe_dump(scen.to_dict(), sort_keys=False))
    assert scenarios.load(str(f)) == scen
    w_ref, mLa, mLp = scen.samples(0.001)
    assert np.all(np.abs(w_ref) <= 0.9) and np.all(np.abs(mLa + mLp) <= 0.8)


def test_suite_profiles_are_what_they_say() -> None:
    """low_speed stays at |w_ref| <= 0.06, passive_w30 is passive at w0 = 30, xi = 0.5."""
    w_ref, _, _ = HELD_OUT["low_speed"].build().samples(0.001)
    assert np.abs(w_ref).max() <= 0.06 + 1e-12
    p = HELD_OUT["passive_w30"].build()
    assert p.load == "passive" and dict(p.controller) == {"w0": 30.0, "xi": 0.5}


def test_training_of_rig_plus_never_draws_a_held_out_kind() -> None:
    """The training runs of nn_plus: no triangle, no low-speed hold, not the tuning 30/0.5,
    only step or linear pieces (no sine), and every held level at |w| >= 0.1 or zero."""
    from twomass_estimators.neural.shipped import PLUS_PROFILES, PLUS_RUNS, PLUS_SEED

    for i in range(PLUS_RUNS):
        p = draw(PLUS_SEED + i, PLUS_PROFILES)
        assert not {"triangle", "low_hold"} & set(p.segments), p.segments
        assert p.tuning != (30.0, 0.5)
        pts = p.scenario.w_ref.points
        # A hold is two breakpoints of one value; its level is a step, ramp or reversal's.
        for (t0, v0), (t1, v1) in itertools.pairwise(pts):
            if t1 > t0 and v1 == v0 and t0 >= 0.1:
                assert abs(v0) >= PLUS_PROFILES.step_min, (i, t0, v0)
        assert len(pts) < 200 and len(p.scenario.mL.points) < 100  # no sampled sine
