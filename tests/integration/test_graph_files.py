"""Graph files, the launch plan made from them, and node parameters from config metadata."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from twomass_bringup import graph as graphs
from twomass_common import topics
from twomass_common.config import to_dict
from twomass_common.errors import ConfigError
from twomass_control.controller import ControllerParams
from twomass_plant.params import PlantParams
from twomass_sim.runconfig import resolve


def test_default_graph_plans_one_process_per_node_and_estimator() -> None:
    """The shipped graph gives plant, reference, controller, one node per estimator and a
    recorder that records every contract topic of the run."""
    cfg = resolve(scenario="step", plant="rig", feedback="kalman", estimators=("luenberger",))
    nodes = graphs.plan(graphs.load_graph("default"), cfg, scenario="step", record="/tmp/x")
    by = {n.name: n for n in nodes}
    assert list(by) == ["plant", "reference", "controller", "estimator_luenberger",
                        "estimator_kalman", "recorder"]
    plant = by["plant"].parameters
    assert {k: plant[k] for k in to_dict(cfg.plant)} == to_dict(cfg.plant)
    assert plant["preset"] == "rig" and plant["mode"] == "lockstep"
    assert by["controller"].parameters["feedback"] == "kalman"
    assert topics.estimate_topic("kalman") in by["controller"].subscribes
    assert topics.CLOCK not in by["recorder"].parameters["topics"]
    assert set(by["recorder"].parameters["topics"]) >= {
        topics.RUN_INFO, topics.estimate_topic("luenberger"),
        topics.estimate_topic("kalman")}
    assert by["reference"].parameters["use_sim_time"] is True
    assert "-r" in by["plant"].argv(Path("p.yaml"), Path("/nonexistent"))


def test_graph_without_record_has_no_recorder_and_realtime_has_no_clock() -> None:
    """No --record: no recorder; real-time: no /clock and no sim time."""
    cfg = resolve(scenario="step")
    nodes = graphs.plan(graphs.load_graph("default"), cfg, scenario="step", mode="realtime")
    assert [n.role for n in nodes] == ["plant", "reference", "controller"]
    assert topics.CLOCK not in nodes[0].publishes
    assert nodes[1].parameters["use_sim_time"] is False


@pytest.mark.parametrize(("text", "words"), [
    ("nodes: {plant: {executable: twomass-plant}}", "no controller node"),
    ("nodes: {plant: {executable: twomass-plant, colour: red}}", "unknown key 'colour'"),
    ("nodes: {plant: {role: plant}, controller: {executable: twomass-controller}}",
     "missing 'executable'"),
    ("nodes: {plant: {executable: x, role: boss}}", "role 'boss'"),
    ("nodes: [plant]", "'nodes' must be a mapping"),
    ("nodes: {plant: {executable: twomass-plant}", "malformed YAML"),
])
def test_bad_graph_file_is_one_line_naming_the_problem(tmp_path: Path, text: str,
                                                       words: str) -> None:
    """Each mistake in a graph file is a ConfigError naming the file and what is wrong."""
    p = tmp_path / "g.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        graphs.load_graph(str(p))
    assert words in str(exc.value) and str(p) in str(exc.value)
    assert "\n" not in str(exc.value)


def test_graph_parameters_override_the_run_and_names_must_be_unique(tmp_path: Path) -> None:
    """A graph file's own parameters win over the run's; a duplicate node name is refused."""
    p = tmp_path / "g.yaml"
    p.write_text("nodes:\n  plant: {executable: twomass-plant, parameters: {timeout: 3.0}}\n"
                 "  controller: {executable: twomass-controller}\n"
                 "  twin: {executable: twomass-controller, role: controller, namespace: /b}\n")
    nodes = graphs.plan(graphs.load_graph(str(p)), resolve(scenario="step"), scenario="step")
    assert nodes[0].parameters["timeout"] == 3.0
    assert nodes[2].fqn == "/b/twin"
    p.write_text("nodes:\n  plant: {executable: twomass-plant}\n"
                 "  controller: {executable: twomass-controller}\n"
                 "  estimator_{estimator}: {executable: twomass-estimator}\n"
                 "  estimator_kalman: {executable: my-tool}\n")
    with pytest.raises(ConfigError, match="estimator_kalman is used twice"):
        graphs.plan(graphs.load_graph(str(p)), resolve(scenario="step", feedback="kalman"),
                    scenario="step")


@pytest.fixture
def rcl() -> Iterator[Any]:
    """An rclpy context of this test (no traffic: only parameters are exercised)."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    yield ctx
    ctx.try_shutdown()


def test_config_parameters_carry_doc_range_and_refuse_bad_values(rcl: Any) -> None:
    """Every field is a parameter with its doc and range; a set outside the range, of NaN or
    on a read-only field is refused with the reason, and the config stays as it was."""
    import rclpy
    from rclpy.parameter import Parameter

    from twomass_nodes.params import ConfigParameters

    node = rclpy.create_node("params_test", context=rcl)
    try:
        cp = ConfigParameters(node, ControllerParams(), "controller", read_only=("Ts",))
        desc = node.describe_parameter("w0")
        assert "resonant frequency" in desc.description and "[1/s]" in desc.description
        assert desc.floating_point_range[0].from_value == 0.0
        assert math.isinf(desc.floating_point_range[0].to_value)
        for name, value in (("w0", -1.0), ("w0", 0.0), ("xi", math.nan), ("Ts", 0.002)):
            res = node.set_parameters([Parameter(name, value=value)])[0]
            assert not res.successful and res.reason, (name, value)
        assert cp.take_change() is None
        res = node.set_parameters([Parameter("w0", value=45)])[0]  # an int for a float
        assert res.successful
        new = cp.take_change()
        assert new is not None and new.w0 == 45.0 and isinstance(new.w0, float)
    finally:
        node.destroy_node()


def test_bad_override_at_start_is_a_config_error(rcl: Any) -> None:
    """A -p override out of range stops the node at start with one ConfigError line."""
    import rclpy
    from rclpy.parameter import Parameter

    from twomass_nodes.params import ConfigParameters

    node = rclpy.create_node("params_test2", context=rcl,
                             parameter_overrides=[Parameter("Tc", value=-0.1)])
    try:
        with pytest.raises(ConfigError) as exc:
            ConfigParameters(node, PlantParams(), "plant", read_only=True)
        assert "Tc" in str(exc.value) and "\n" not in str(exc.value)
    finally:
        node.destroy_node()
