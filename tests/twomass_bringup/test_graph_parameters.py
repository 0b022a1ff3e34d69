"""A graph file's parameters must be ones its nodes declare: checked before any start."""

from __future__ import annotations

from pathlib import Path

import pytest

from twomass_bringup.graph import declared_parameters, load_graph, plan
from twomass_common.errors import ConfigError
from twomass_sim.runconfig import resolve


def _graph(tmp_path: Path, estimator_params: str, controller_params: str = "{}") -> Path:
    g = tmp_path / "g.yaml"
    g.write_text("nodes:\n  plant: {executable: twomass-plant}\n"
                 f"  controller: {{executable: twomass-controller, parameters: "
                 f"{controller_params}}}\n"
                 f"  estimator_{{estimator}}: {{executable: twomass-estimator, parameters: "
                 f"{estimator_params}}}\n")
    return g


def test_typo_in_graph_parameters_is_refused(tmp_path: Path) -> None:
    """``controller: {w00: 45}`` names node, parameter and the declared names."""
    cfg = resolve(scenario="step", estimators=("kalman",))
    spec = load_graph(str(_graph(tmp_path, "{}", "{w00: 45}")))
    with pytest.raises(ConfigError, match=r"node 'controller'.*'w00'.*w0, xi"):
        plan(spec, cfg, scenario="step")


def test_estimator_config_fields_are_known(tmp_path: Path) -> None:
    """A Kalman filter's own config field is a parameter of its node; a typo of it is not."""
    cfg = resolve(scenario="step", estimators=("kalman",))
    nodes = plan(load_graph(str(_graph(tmp_path, "{q_ms: 0.5}"))), cfg, scenario="step")
    est = next(n for n in nodes if n.role == "estimator")
    assert est.parameters["q_ms"] == 0.5
    with pytest.raises(ConfigError, match=r"estimator_kalman.*'q_mss'"):
        plan(load_graph(str(_graph(tmp_path, "{q_mss: 0.5}"))), cfg, scenario="step")


def test_other_executables_are_not_checked() -> None:
    """Executables that are not twomass nodes declare what they like."""
    assert declared_parameters("my-own-node") is None
    names = declared_parameters("/opt/bin/twomass-plant")
    assert names is not None and {"Tc", "rate", "use_sim_time"} <= names
