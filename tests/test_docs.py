"""The docs held to the code: names resolve, quoted defaults are the nodes' own, paths exist."""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import REPO
from twomass_common.config import describe
from twomass_control.controller import ControllerParams
from twomass_plant.params import PlantParams

DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("**/*.md"))]
_SPAN = re.compile(r"`([^`\n]+)`")
_DOTTED = re.compile(r"twomass_[a-z_]+(?:\.[A-Za-z_][A-Za-z0-9_]*)+")
# rclpy's own parameters: described by rclpy, not by us.
_RCLPY_PARAMS = {"use_sim_time", "start_type_description_service"}


def _dotted_names() -> list[tuple[str, str]]:
    """(doc, name) of every backticked ``twomass_*.module.name`` in docs/ and the README."""
    out = set()
    for doc in DOCS:
        for span in _SPAN.finditer(doc.read_text()):
            out |= {(doc.relative_to(REPO).as_posix(), m.group(0))
                    for m in _DOTTED.finditer(span.group(1))}
    return sorted(out)


def _resolve(name: str) -> Any:
    """Import the longest module prefix of ``name``, then getattr the rest."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(name)


def test_the_docs_name_some_modules() -> None:
    """The scan finds the names the docs are known to use (it is not looking at nothing)."""
    names = {n for _, n in _dotted_names()}
    assert {"twomass_nodes.join.SampleJoin", "twomass_control.controller.ControllerStruct",
            "twomass_plant.kernels.PlantStruct"} <= names


@pytest.mark.parametrize(("doc", "name"), _dotted_names(), ids=lambda x: x)
def test_every_dotted_name_resolves(doc: str, name: str) -> None:
    """``twomass_pkg.module.name`` in backticks imports, and the name is there."""
    try:
        _resolve(name)
    except (ImportError, AttributeError) as exc:
        raise AssertionError(f"{doc}: `{name}` does not resolve ({exc})") from None


def test_paths_the_code_cites_exist() -> None:
    """A test, doc or benchmark file named in a docstring or comment under src/ exists."""
    cited = re.compile(r"\b((?:tests|docs|bench)/[\w/.-]+\.(?:py|md))\b")
    missing = [f"{p.relative_to(REPO)}: {m.group(1)}"
               for p in sorted((REPO / "src").glob("*/*/**/*.py"))
               for m in cited.finditer(p.read_text()) if not (REPO / m.group(1)).exists()]
    assert not missing, missing


# -- node parameters ----------------------------------------------------------------------

@dataclass(frozen=True)
class Declared:
    """One parameter as a node declares it."""

    value: Any  # the default
    description: str


def _nodes(tmp: Path) -> Iterator[tuple[str, Callable[..., Any], list[Any]]]:
    """(name, class, parameter overrides) of every node executable of ours."""
    from rclpy.parameter import Parameter

    from twomass_nodes.controller import ControllerNode
    from twomass_nodes.estimator import EstimatorNode
    from twomass_nodes.plant import PlantNode
    from twomass_nodes.recorder import RecorderNode
    from twomass_nodes.reference import ReferenceNode
    from twomass_nodes.viewer import ViewerNode

    # The recorder first: nothing of the others there yet for it to record.
    yield "recorder", RecorderNode, [Parameter("output", value=str(tmp / "bag"))]
    yield "viewer", ViewerNode, [Parameter("port", value=0)]
    yield "plant", PlantNode, []
    yield "reference", ReferenceNode, []
    yield "controller", ControllerNode, []
    yield "estimator", EstimatorNode, [Parameter("estimator", value="kalman"),
                                       Parameter("autostart", value=False)]


@pytest.fixture(scope="module")
def declared(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Declared]]:
    """node -> parameter -> default and description, read from the nodes themselves."""
    import rclpy

    from twomass_testing.plugin import next_domain_id

    out: dict[str, dict[str, Declared]] = {}
    ctx = rclpy.Context()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        rclpy.init(args=[], context=ctx, domain_id=next_domain_id())
    try:
        for name, cls, overrides in _nodes(tmp_path_factory.mktemp("nodes")):
            node = cls(context=ctx, parameter_overrides=overrides)
            try:
                params = {n: Declared(node.get_parameter(n).value,
                                      node.describe_parameter(n).description)
                          for n in node.list_parameters([], 0).names}
                for p in overrides:  # what the test set is not a default
                    params.pop(p.name)
                out[name] = params
            finally:
                if hasattr(node, "bag"):
                    node.bag.close()
                if hasattr(node, "close"):
                    node.close()
                node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    return out


def test_every_node_parameter_has_a_description(
        declared: dict[str, dict[str, Declared]]) -> None:
    """``twomass param`` and ``ros2 param describe`` have something to say for every one."""
    bare = [f"{node}.{name}" for node, params in declared.items()
            for name, d in params.items() if name not in _RCLPY_PARAMS and not d.description]
    assert not bare, bare


def _in_description(node: str, param: str, pattern: str) -> Callable[..., str]:
    """The value a node's own description of ``param`` gives (group 1 of ``pattern``)."""
    def value(declared: dict[str, dict[str, Declared]]) -> str:
        text = declared[node][param].description
        m = re.search(pattern, text)
        assert m is not None, f"{node}.{param}: {pattern!r} not in {text!r}"
        return m.group(1)
    return value


def _default(node: str, param: str) -> Callable[..., Any]:
    """The default a node declares for ``param``."""
    return lambda declared: declared[node][param].value


def _field(cls: type, name: str) -> Callable[..., Any]:
    """The ``param()`` default of a config dataclass field."""
    return lambda declared: describe(cls)[name]["default"]


_LOCKSTEP_WAIT = _in_description("controller", "feedback_timeout",
                                 r"0: ([\d.]+) s of wall-clock time in lockstep")
_REALTIME_WAIT = _in_description("controller", "feedback_timeout",
                                 r"(\d+) periods in real time")

# (doc, what the doc says with the quoted value as group 1, where the value comes from).
# A doc reworded: update its pattern here, not the number.
QUOTES: list[tuple[str, str, Callable[..., Any]]] = [
    ("README.md", r"silent for `feedback_timeout` s \(default `(\w+)`",
     _default("controller", "feedback_fallback")),
    ("README.md", r"0 picks ([\d.]+) s of wall time in lockstep", _LOCKSTEP_WAIT),
    ("README.md", r"lockstep, (\d+) samples in real time", _REALTIME_WAIT),
    ("docs/estimator-plugins.md", r"`feedback_timeout` \(0: ([\d.]+) s of wall-clock time",
     _LOCKSTEP_WAIT),
    ("docs/estimator-plugins.md", r"lockstep, (\d+) periods in real time", _REALTIME_WAIT),
    ("docs/estimator-plugins.md", r"falls back to `feedback_fallback` \(default\s+`(\w+)`",
     _default("controller", "feedback_fallback")),
    ("docs/graph.md", r"back to `feedback_fallback` \(default `(\w+)`",
     _default("controller", "feedback_fallback")),
    ("docs/graph.md", r"`feedback_timeout` ([\d.]+) \(the default\)",
     _default("controller", "feedback_timeout")),
    ("docs/graph.md", r"`feedback_timeout` [\d.]+ \(the default\) means ([\d.]+) s",
     _LOCKSTEP_WAIT),
    ("docs/graph.md", r"\(a number of samples, default (\d+), 0: off\)",
     _default("plant", "command_timeout")),
    ("docs/hosts.md", r"periods without a fresh command \(default (\d+)\)",
     _default("plant", "command_timeout")),
    ("docs/development.md", r"command watchdog \((\d+) samples by default\)",
     _default("plant", "command_timeout")),
    ("docs/simulation.md", r"`substeps` substeps per sampling period \(default (\d+)",
     _field(PlantParams, "substeps")),
    ("docs/control-design.md", r"\+-me_max \(default ([\d.]+) p\.u\.\)",
     _field(ControllerParams, "me_max")),
]


def _same(quoted: str, value: Any) -> bool:
    """A quoted number equals the value as a number, anything else as text."""
    try:
        return float(quoted) == float(value)
    except (TypeError, ValueError):
        return quoted == str(value)


@pytest.mark.parametrize(("doc", "pattern", "truth"), QUOTES,
                         ids=[f"{d}:{p[:30]}" for d, p, _ in QUOTES])
def test_quoted_defaults_are_the_nodes_own(doc: str, pattern: str, truth: Callable[..., Any],
                                           declared: dict[str, dict[str, Declared]]) -> None:
    """Each default a doc quotes is what the node declares (or its parameter's metadata)."""
    text = " ".join((REPO / doc).read_text().split())  # a quote may wrap over lines
    found = re.findall(pattern.replace(r"\s+", " "), text)
    assert found, f"{doc} no longer says {pattern!r}: update the pattern in tests/test_docs.py"
    want = truth(declared)
    wrong = [q for q in found if not _same(q, want)]
    assert not wrong, f"{doc} quotes {wrong[0]} where the code says {want}"
