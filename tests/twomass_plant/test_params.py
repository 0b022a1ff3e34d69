"""Presets and parameter checks."""

from __future__ import annotations

import dataclasses
import math

import pytest

from twomass_common.config import override
from twomass_common.errors import ConfigError
from twomass_plant import PRESETS, PlantParams, preset
from twomass_plant.params import MAX_SAMPLES, check_run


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


@pytest.mark.parametrize(("values", "message"), [
    ({"T1": "inf"}, r"^parameter 'plant.T1' = inf s: expected a finite number$"),
    ({"Ts": "inf"}, r"^parameter 'plant.Ts' = inf s: expected a finite number$"),
    ({"me_noise": "inf"}, r"^parameter 'plant.me_noise' = inf p.u.: expected a finite number$"),
    ({"w_N": "inf"}, r"^parameter 'plant.w_N' = inf rad/s: expected a finite number$"),
    ({"me_max": "-inf"}, r"^parameter 'plant.me_max' = -inf p.u.: expected > 0.0 p.u.$"),
    ({"Tc": 1e-320}, r"^parameter 'plant.Tc' = 1e-320 s: expected >= 2.2\d+e-308 s "),
    ({"Tm": 1e-320}, r"^parameter 'plant.Tm' = 1e-320 s: expected >= 2.2\d+e-308 s "),
    ({"substeps": 0}, r"^parameter 'plant.substeps' = 0: expected >= 1$"),
    ({"substeps": "inf"}, r"^parameter 'plant.substeps' = 'inf': expected a int$"),
    ({"ppr": 2**60}, r"^parameter 'plant.ppr' = \d+: expected <= 2\*\*53$"),
    ({"Ts": 3e-308, "w_N": 1e-300}, r"'plant.w_N' = 1e-300 rad/s: expected an encoder speed "
                                    r"quantum"),
])
def test_values_single_ranges_miss_are_refused(values: dict[str, object], message: str) -> None:
    """inf, subnormal divisors and counts the kernel cannot use are one ConfigError line."""
    with pytest.raises(ConfigError, match=message) as info:
        override(preset("rig"), values, "plant")
    assert "\n" not in str(info.value)


def test_checks_hold_however_the_params_are_built() -> None:
    """A direct construction or a replace is checked as override is; me_max = inf is allowed."""
    with pytest.raises(ConfigError, match=r"'plant.Ts' = inf s"):
        PlantParams(Ts=math.inf)
    with pytest.raises(ConfigError, match=r"'plant.substeps' = 2.5: expected an integer"):
        dataclasses.replace(PlantParams(), substeps=2.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"'plant.ppr' = True: expected an integer"):
        PlantParams(ppr=True)
    assert math.isinf(override(preset("rig"), {"me_max": "inf"}, "plant").me_max)


def test_run_length_is_bounded() -> None:
    """check_run gives the sample count, refusing 0 samples or more than MAX_SAMPLES."""
    assert check_run(PlantParams(), 3.0) == 3000
    assert check_run(dataclasses.replace(PlantParams(), Ts=2.0), 3.0) == 2  # round(1.5)
    with pytest.raises(ConfigError, match=r"^parameter 'plant.Ts' = 1e-09 s: a 3 s run would "
                       r"be 3000000000 samples \(at least 38\d GiB of memory\); expected at "
                       rf"most {MAX_SAMPLES} samples \(Ts >= 1.5e-06 s\)$"):
        check_run(dataclasses.replace(PlantParams(), Ts=1e-9), 3.0)
    with pytest.raises(ConfigError, match=r"3e\+300 samples"):
        check_run(dataclasses.replace(PlantParams(), Ts=1e-300), 3.0)
    with pytest.raises(ConfigError, match=r"a 3 s run would be 0 samples; expected at least 1"):
        check_run(dataclasses.replace(PlantParams(), Ts=7.0), 3.0)
