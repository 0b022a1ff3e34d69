"""Presets and parameter checks."""

from __future__ import annotations

import math

import pytest

from twomass_common.config import override
from twomass_common.errors import ConfigError
from twomass_plant import PRESETS, preset


def test_presets() -> None:
    """rig has every effect on, clean only ideal sensors, ideal is linear."""
    assert set(PRESETS) == {"rig", "clean", "ideal"}
    rig, clean, ideal = preset("rig"), preset("clean"), preset("ideal")
    assert rig.ppr == 36000 and rig.me_noise > 0 and rig.eps > 0
    assert clean.ppr == 0 and clean.me_noise == 0 and clean.eps == rig.eps
    assert ideal.eps == 0 and ideal.mf1_c == ideal.mf2_v == 0 and ideal.Tm == 0
    assert math.isinf(ideal.me_max)


def test_unknown_preset() -> None:
    """An unknown preset names itself and the choices."""
    with pytest.raises(ConfigError, match=r"unknown plant preset 'lab'.*rig, clean, ideal"):
        preset("lab")


@pytest.mark.parametrize(("values", "message"), [
    ({"Tc": -0.1}, r"plant.Tc' = -0.1 s: expected > 0.0 s"),
    ({"Tm": -1}, r"plant.Tm' = -1.0 s: expected >= 0.0 s"),
    ({"foo": 1}, r"unknown parameter 'plant.foo'"),
    ({"ppr": 1.5}, r"plant.ppr' = 1.5: expected a int"),
    ({"T1": "abc"}, r"plant.T1' = 'abc': expected a float"),
    ({"T1": float("nan")}, r"plant.T1' is NaN"),
])
def test_bad_values_are_named(values: dict[str, object], message: str) -> None:
    """A wrong value or name is one ConfigError that names the parameter."""
    with pytest.raises(ConfigError, match=message):
        override(preset("rig"), values, "plant")
