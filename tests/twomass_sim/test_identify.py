"""Identification against a rig model that is not the project's kernel (short records)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.twomass_sim.rigmodel import PLANTS, record
from twomass_common.errors import BagError
from twomass_plant.params import preset
from twomass_sim.identify.data import IdentData
from twomass_sim.identify.run import Identification, identify

PLANT = PLANTS[0]


def as_data(rec: dict[str, np.ndarray], name: str, *, w2: bool = True) -> IdentData:
    """The record as identification reads it from a bag."""
    return IdentData(name, 1e-3, rec["w1"], rec["me"], rec["w2"] if w2 else None,
                     rec["me_ref"], rec["mL"], True)


@pytest.fixture(scope="module")
def records() -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """A 5 s ident record and an unseen 3 s profile of the light-load test rig."""
    return record(PLANT, 5.0, seed=5), record(PLANT, 3.0, seed=7)


@pytest.fixture(scope="module")
def result(records: tuple[dict[str, np.ndarray], dict[str, np.ndarray]]) -> Identification:
    """The identification of the ident record, validated on the unseen profile."""
    return identify(as_data(records[0], "ident"), preset("rig"),
                    validate=as_data(records[1], "unseen"))


def within(got: float, true: float, rel: float, absolute: float = 0.0) -> bool:
    """Relative (or absolute) tolerance."""
    return abs(got - true) <= max(rel * abs(true), absolute)


def test_constants_and_resonance(result: Identification) -> None:
    """T1, T2, Tc within 3 %, the resonance within 1.5 %."""
    v = result.values
    for name in ("T1", "T2", "Tc"):
        assert within(v[name], getattr(PLANT, name), 0.03), (name, v[name])
    assert within(result.resonance_hz * 2 * np.pi, PLANT.resonance, 0.015)
    assert 0 < result.antiresonance_hz < result.resonance_hz


def test_backlash_and_friction(result: Identification) -> None:
    """Backlash and friction within 25 % or 0.005 p.u."""
    v = result.values
    for ours, theirs in (("eps", "eps"), ("mf1_c", "Fc1"), ("mf1_v", "Fv1"),
                         ("mf2_c", "Fc2"), ("mf2_v", "Fv2")):
        assert within(v[ours], getattr(PLANT, theirs), 0.25, 0.005), (ours, v[ours])


def test_fit_on_an_unseen_profile(result: Identification) -> None:
    """NRMSE fit >= 95 % on w1 and w2 of a profile the estimates did not see."""
    assert result.validation == "unseen"
    assert result.fits["w1"] >= 95.0 and result.fits["w2"] >= 95.0, result.fits
    assert set(result.plant_section()) >= {"T1", "T2", "Tc", "eps", "Tm", "Ts"}
    assert all(np.isfinite(list(result.ci95.values())))


def test_motor_side_only(records: tuple[dict[str, np.ndarray], dict[str, np.ndarray]]
                         ) -> None:
    """Without w2: what needs the load encoder is kept at the prior, and said so."""
    res = identify(as_data(records[0], "ident", w2=False), preset("rig"))
    assert "eps" in res.kept and res.plant.eps == preset("rig").eps
    assert within(res.values["T1"] + res.values["T2"], PLANT.T1 + PLANT.T2, 0.05)
    assert res.fits["w1"] >= 90.0 and "w2" not in res.fits


def test_short_or_unexcited_record_is_refused() -> None:
    """A record too short, or one without torque excitation, names what is missing."""
    rec = {k: np.zeros(3000) for k in ("w1", "w2", "me", "me_ref", "mL")}
    with pytest.raises(BagError, match=r"no torque excitation.*no speed changes"):
        identify(as_data(rec, "flat"), preset("rig"))
    short = {k: v[:800] for k, v in rec.items()}
    with pytest.raises(BagError, match="expected at least 2 s"):
        identify(as_data(short, "short"), preset("rig"))
