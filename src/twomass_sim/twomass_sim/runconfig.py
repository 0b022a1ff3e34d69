"""Resolve a run's settings: scenario, plant preset, overrides from a file and ``--set``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twomass_common import scenarios
from twomass_common.config import load_yaml_mapping, override, parse_assignments, to_dict
from twomass_common.errors import ConfigError
from twomass_common.loading import shorten
from twomass_common.scenarios import Scenario
from twomass_common.sources import FEEDBACK_BUILTIN
from twomass_control.controller import ControllerParams, gains
from twomass_plant.params import PlantParams, check_run, preset

__all__ = ["FEEDBACK_BUILTIN", "RunConfig", "from_record", "resolve"]

SECTIONS = ("plant", "controller")


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides a run; ``record()`` is what the bag keeps of it."""

    scenario: Scenario
    preset: str
    plant: PlantParams
    controller: ControllerParams
    feedback: str = "true"
    estimators: tuple[str, ...] = ()
    models: dict[str, str] = field(default_factory=dict)

    @property
    def feedbacks(self) -> bool:
        """Whether the k1, k2 feedbacks are on (off only for the classical PI)."""
        return self.feedback != "none"

    def record(self) -> dict[str, Any]:
        """The JSON-able record of the run kept on /twomass/run_info."""
        g = gains(self.controller, feedbacks=self.feedbacks)
        return {
            "scenario": self.scenario.to_dict(), "preset": self.preset,
            "seed": self.plant.seed, "feedback": self.feedback,
            "estimators": list(self.estimators), "models": dict(self.models),
            "plant": to_dict(self.plant), "controller": to_dict(self.controller),
            "gains": g._asdict(),
        }


def _merge(into: dict[str, dict[str, Any]], more: dict[str, Any], where: str) -> None:
    for section, values in more.items():
        if section not in SECTIONS:
            raise ConfigError(f"{where}: unknown section {shorten(section)} (expected one of: "
                              f"{', '.join(SECTIONS)})")
        if not isinstance(values, dict):
            raise ConfigError(f"{where}: section {shorten(section)} must be a mapping of "
                              "parameter: value")
        into.setdefault(section, {}).update(values)


def resolve(*, scenario: str | Scenario, plant: str = "rig", feedback: str = "true",
            estimators: tuple[str, ...] = (), params_file: str | Path | None = None,
            assignments: list[str] | None = None) -> RunConfig:
    """Build a RunConfig; later sources win: preset < scenario < file < ``--set``.

    ``scenario`` is a built-in name, a YAML file, or a Scenario already built.
    """
    scen = scenario if isinstance(scenario, Scenario) else scenarios.load(scenario)
    values: dict[str, dict[str, Any]] = {}
    if params_file is not None:
        _merge(values, load_yaml_mapping(params_file, "parameter file"), str(params_file))
    _merge(values, parse_assignments(assignments or []), "--set")
    plant_p = override(preset(plant), values.get("plant", {}), "plant")
    check_run(plant_p, scen.duration)  # before any per-sample array exists
    ctrl_values = {**dict(scen.controller), **values.get("controller", {})}
    ctrl_p = override(ControllerParams(), ctrl_values, "controller")
    if "Ts" in ctrl_values and ctrl_p.Ts != plant_p.Ts:
        raise ConfigError(f"parameter 'controller.Ts' = {ctrl_values['Ts']}: expected the "
                          f"plant's sampling period {plant_p.Ts} s (set plant.Ts instead)")
    ctrl_p = dataclasses.replace(ctrl_p, Ts=plant_p.Ts)
    ests = tuple(dict.fromkeys(estimators))
    if feedback not in FEEDBACK_BUILTIN and feedback not in ests:
        ests = (*ests, feedback)
    return RunConfig(scen, plant, plant_p, ctrl_p, feedback, ests)


def from_record(info: dict[str, Any], where: str) -> RunConfig:
    """Rebuild the RunConfig of a recorded run from its run_info (``twomass simulate --repeat``)."""
    from twomass_common.errors import BagError

    try:
        scen = scenarios.from_mapping(info["scenario"], where)
        plant_p = override(PlantParams(), info["plant"], "plant")
        check_run(plant_p, scen.duration)
        ctrl_p = override(ControllerParams(), info["controller"], "controller")
        return RunConfig(scen, str(info["preset"]), plant_p, ctrl_p, str(info["feedback"]),
                         tuple(info.get("estimators", ())), dict(info.get("models", {})))
    except KeyError as exc:
        raise BagError(f"{where}: run_info lacks {shorten(exc.args[0])}; cannot repeat the "
                       "run") from None
    except (TypeError, AttributeError, ValueError):
        raise BagError(f"{where}: run_info is malformed (expected the mapping a run "
                       "writes); cannot repeat the run") from None
