"""The random profile generator: seeded, of the kinds asked for, loadable as a scenario."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from twomass_common import profiles, scenarios
from twomass_common.errors import ConfigError
from twomass_common.profiles import KINDS, TUNINGS, ProfileSpec, draw


@pytest.mark.pinned
def test_same_seed_same_profile_other_seed_other_profile() -> None:
    """A seed decides the whole profile; two seeds give two profiles."""
    a, b = draw(7), draw(7)
    assert a == b and a.scenario.to_dict() == b.scenario.to_dict()
    assert draw(8).scenario.to_dict() != a.scenario.to_dict()
    assert a.scenario.name == "random_7" and a.scenario.seed == 7


def test_every_kind_load_and_tuning_is_drawn_over_seeds() -> None:
    """Over a few dozen seeds each segment kind, both loads and every tuning occur."""
    drawn = [draw(s) for s in range(60)]
    assert {k for p in drawn for k in p.segments} == set(KINDS)
    assert {p.load for p in drawn} == {"active", "passive"}
    assert {p.tuning for p in drawn} == set(TUNINGS)
    for p in drawn:
        w0, xi = p.tuning
        assert dict(p.scenario.controller) == {"w0": w0, "xi": xi}
        assert p.scenario.load == p.load


@pytest.mark.parametrize("kind", KINDS)
def test_a_spec_of_one_kind_draws_only_that_kind(kind: str) -> None:
    """kinds=(K,) gives segments of K only, with speeds in the spec's ranges."""
    spec = ProfileSpec(kinds=(kind,), duration=6.0)
    for seed in range(5):
        p = draw(seed, spec)
        assert set(p.segments) == {kind}
        w_ref, mLa, mLp = p.scenario.samples(0.001)
        assert np.all(np.abs(w_ref) <= spec.w_max + 1e-9)
        if kind == "low_hold":
            assert np.all(np.abs(w_ref) <= spec.low_max + 1e-9)
        if kind == "reversal":
            assert np.any(w_ref > 0.05) and np.any(w_ref < -0.05)  # through zero
        assert np.all(np.abs(mLa + mLp) <= spec.m_max + 1e-9)


def test_passive_loads_are_magnitudes_and_active_ones_take_both_signs() -> None:
    """A passive load opposes the load speed: its mL is >= 0; an active one has either sign."""
    spec = ProfileSpec(loads=("passive",))
    for seed in range(5):
        _, mLa, mLp = draw(seed, spec).scenario.samples(0.001)
        assert not mLa.any() and mLp.min() >= 0.0 and mLp.max() > 0.0
    signs = set()
    for seed in range(10):
        _, mLa, _ = draw(seed, ProfileSpec(loads=("active",))).scenario.samples(0.001)
        signs |= set(np.sign(mLa[mLa != 0]).tolist())
    assert signs == {-1.0, 1.0}


def test_profile_loads_with_the_scenario_loader(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Written as YAML, the profile reads back through scenarios.load unchanged."""
    scen = draw(3).scenario
    f = tmp_path / "r3.yaml"
    f.write_text(yaml.safe_dump(scen.to_dict(), sort_keys=False))
    back = scenarios.load(str(f))
    assert back == scen
    assert np.array_equal(back.samples(0.001)[0], scen.samples(0.001)[0])


@pytest.mark.parametrize(("spec", "words"), [
    (ProfileSpec(kinds=("zigzag",)), "profile kinds zigzag"),
    (ProfileSpec(kinds=()), "profile kinds"),
    (ProfileSpec(loads=("heavy",)), "profile loads heavy"),
    (ProfileSpec(duration=0.5), "duration"),
    (ProfileSpec(low_max=0.2), "low_max < step_min"),
    (ProfileSpec(tunings=((0.0, 1.0),)), "tunings")])
def test_bad_spec_is_one_config_error(spec: ProfileSpec, words: str) -> None:
    """A spec no profile can come from: one ConfigError naming what is wrong."""
    with pytest.raises(ConfigError, match=words):
        profiles.draw(0, spec)


def test_bad_seed_is_refused() -> None:
    """A negative or non-integer seed: ConfigError."""
    for seed in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="seed"):
            draw(seed)  # type: ignore[arg-type]
