"""Built-in scenarios and scenario files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from twomass_common import scenarios
from twomass_common.errors import ScenarioError


def test_step_scenario() -> None:
    """step: w_ref 0 until 0.1 s, then 0.1 p.u.; no load; 1.0 s."""
    s = scenarios.load("step")
    w_ref, mLa, mLp = s.samples(0.001)
    assert s.duration == 1.0 and w_ref.size == 1000
    assert np.all(w_ref[:100] == 0) and np.all(w_ref[100:] == 0.1)
    assert not mLa.any() and not mLp.any()


@pytest.mark.pinned
def test_training_covers_the_range_and_repeats() -> None:
    """training: both directions, wide speed range, several loads; the same every time."""
    a, b = scenarios.load("training"), scenarios.load("training")
    assert a == b
    w_ref, mLa, _ = a.samples(0.001)
    assert w_ref.min() < -0.7 and w_ref.max() > 0.7
    assert len(np.unique(np.round(mLa, 3))) >= 5 and mLa.min() < 0 < mLa.max()
    assert scenarios.load("testing") != a


def test_rig_scenarios_have_passive_load_from_1_5_s() -> None:
    """rig_02 / rig_04: reversal at 0.2 / 0.4 p.u., passive 0.8 p.u. from 1.5 s, w0 = 45."""
    for name, level in (("rig_02", 0.2), ("rig_04", 0.4)):
        s = scenarios.load(name)
        w_ref, mLa, mLp = s.samples(0.001)
        assert w_ref.max() == level and w_ref.min() == -level
        assert not mLa.any() and mLp[1499] == 0 and mLp[1500] == 0.8
        assert dict(s.controller) == {"w0": 45.0, "xi": 1.0}


def test_file_round_trip(tmp_path: Path) -> None:
    """A scenario written in its documented form loads back equal."""
    s = scenarios.load("closed_loop")
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(s.to_dict()))
    assert scenarios.load(str(f)) == s


def test_linear_interpolation_and_jumps() -> None:
    """linear ramps between points; a repeated time is a jump."""
    sig = scenarios.Signal(((0.0, 0.0), (1.0, 1.0), (1.0, -1.0), (2.0, -1.0)), "linear")
    assert np.allclose(sig.at(np.array([0.5, 0.999, 1.0, 1.5])), [0.5, 0.999, -1.0, -1.0])


def test_unknown_name() -> None:
    """An unknown name lists the built-ins."""
    with pytest.raises(ScenarioError, match=r"unknown scenario 'x'.*closed_loop"):
        scenarios.load("x")


def test_ident_profile_excites_both_directions() -> None:
    """``ident``: 10 s, no load, levels both ways, a PRBS on the reference every 4 ms."""
    s = scenarios.load("ident")
    w_ref, mLa, mLp = s.samples(1e-3)
    assert s.duration == 10.0 and not mLa.any() and not mLp.any()
    assert w_ref.max() > 0.6 and w_ref.min() < -0.6
    assert np.count_nonzero(np.diff(w_ref)) > 1000  # the dither switches often
    assert scenarios.from_mapping(s.to_dict(), "ident") == s
