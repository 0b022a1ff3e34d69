"""Bad scenario, parameter and graph files: one line naming the file, exit code 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import run_cli
from twomass_common import scenarios
from twomass_common.config import load_yaml_mapping, override
from twomass_common.errors import ConfigError, ScenarioError
from twomass_plant.params import PlantParams

NOT_UTF8 = b"name: caf\xe9\nduration: 1.0\n"  # Latin-1, as an editor might save it


def _one_line(proc: object) -> str:
    """The single stderr line of a refused command (exit code 2, no traceback)."""
    assert proc.returncode == 2, (proc.stdout, proc.stderr)  # type: ignore[attr-defined]
    err = proc.stderr  # type: ignore[attr-defined]
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twomass: error: "), err
    return str(lines[0])


def test_not_utf8_yaml_is_a_config_error(tmp_path: Path) -> None:
    """A file that is not UTF-8 is a ConfigError naming it, not a UnicodeDecodeError."""
    f = tmp_path / "latin1.yaml"
    f.write_bytes(NOT_UTF8)
    with pytest.raises(ConfigError, match=r"latin1\.yaml.*not UTF-8"):
        load_yaml_mapping(f, "parameter file")
    with pytest.raises(ScenarioError, match=r"latin1\.yaml.*not UTF-8"):
        scenarios.load(str(f))


@pytest.mark.parametrize("option", ["--scenario", "--params", "--graph"])
def test_not_utf8_files_on_the_cli(tmp_path: Path, option: str) -> None:
    """simulate --scenario/--params and launch --graph with a non-UTF-8 file: one line."""
    f = tmp_path / "latin1.yaml"
    f.write_bytes(NOT_UTF8)
    cmd = (["launch", "--graph", str(f)] if option == "--graph"
           else ["simulate", option, str(f), "--out", str(tmp_path / "b")])
    line = _one_line(run_cli(*cmd))
    assert "latin1.yaml" in line and "UTF-8" in line
    assert not (tmp_path / "b").exists()


def _scenario(tmp_path: Path, extra: str) -> Path:
    f = tmp_path / "s.yaml"
    f.write_text("name: s\nw_ref: {points: [[0.0, 0.0], [0.1, 0.2]]}\n" + extra)
    return f


@pytest.mark.parametrize(("extra", "words"), [
    ("duration: true\n", "duration = True"),
    ("duration: 1.0\nseed: 1.5\n", "seed = 1.5"),
    ("duration: 1.0\nseed: true\n", "seed = True"),
    ("duration: 1.0\nmL: {points: [[0.0, true]]}\n", "mL.points"),
])
def test_bools_and_fractional_seeds_are_refused(tmp_path: Path, extra: str,
                                                words: str) -> None:
    """``duration: true`` is not 1 s and ``seed: 1.5`` is not seed 1."""
    with pytest.raises(ScenarioError, match=words.replace(".", r"\.")):
        scenarios.load(str(_scenario(tmp_path, extra)))


def test_integer_valued_seed_is_kept(tmp_path: Path) -> None:
    """``seed: 3`` (and 3.0) are seed 3."""
    for text in ("3", "3.0"):
        scen = scenarios.load(str(_scenario(tmp_path, f"duration: 1.0\nseed: {text}\n")))
        assert scen.seed == 3 and isinstance(scen.seed, int)


def test_bool_for_number_fields_is_refused() -> None:
    """A YAML true for a float or int field is refused (bool is an int in Python)."""
    with pytest.raises(ConfigError, match=r"'plant\.T1' = True: expected a float"):
        override(PlantParams(), {"T1": True}, "plant")
    with pytest.raises(ConfigError, match="expected a float"):
        override(PlantParams(), {"T1": [0.2]}, "plant")


def test_scenario_sample_count_is_bounded(tmp_path: Path) -> None:
    """A scenario of more than MAX_SAMPLES samples is refused before any array exists."""
    scen = scenarios.load(str(_scenario(tmp_path, "duration: 1.0e6\n")))
    with pytest.raises(ScenarioError, match=f"at most {scenarios.MAX_SAMPLES}"):
        scen.samples(0.001)
    assert scen.n_samples(1.0) == 1_000_000  # the same scenario at a slower rate is fine
    line = _one_line(run_cli("simulate", "--scenario", str(tmp_path / "s.yaml"), "--out",
                             str(tmp_path / "b")))
    assert str(scenarios.MAX_SAMPLES) in line
    assert not (tmp_path / "b").exists()
