"""docker/: the image installs what ``make`` installs; compose runs the default graph's nodes.

Docker itself cannot run here: the files are parsed, and the compose services' commands
are run as local processes over DDS on loopback, which is what each container runs.
"""

from __future__ import annotations

import itertools
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.conftest import REPO, next_domain_id
from twomass_bags.bagio import read_run, sample_table
from twomass_bringup.graph import load_graph, plan
from twomass_plant.params import PlantParams
from twomass_sim.runconfig import resolve

COMPOSE = REPO / "docker" / "compose.yaml"
DOCKERFILE = REPO / "docker" / "Dockerfile"
# The run `twomass demo` makes: its feedback and the Kalman filter beside it.
DEMO = {"scenario": "closed_loop", "plant": "rig", "feedback": "nn_ff_opt",
        "estimators": ("nn_ff_opt", "kalman")}
BAG = "/bags/${RUN:-demo}"


def _compose() -> dict[str, Any]:
    return yaml.safe_load(COMPOSE.read_text())


def _planned() -> dict[str, Any]:
    """The launcher's plan of the demo run on the default graph, by node name."""
    cfg = resolve(scenario=DEMO["scenario"], plant=DEMO["plant"], feedback=DEMO["feedback"],
                  estimators=DEMO["estimators"])
    nodes = plan(load_graph("default"), cfg, scenario=DEMO["scenario"], record=BAG)
    return {n.name: n for n in nodes}


def _ros_params(cmd: list[str]) -> tuple[str, dict[str, Any]]:
    """The node name (``-r __node:=``) and the ``-p NAME:=VALUE`` parameters, YAML-read."""
    name, params = "", {}
    for flag, arg in itertools.pairwise(cmd):
        if flag == "-r" and arg.startswith("__node:="):
            name = arg.split(":=", 1)[1]
        elif flag == "-p":
            k, v = arg.split(":=", 1)
            params[k] = v if "${" in v else yaml.safe_load(v)
    return name, params


def test_services_are_the_default_graphs_nodes() -> None:
    """One service per planned node (estimators of the demo included), plus launch."""
    services = _compose()["services"]
    planned = _planned()
    assert set(services) == {*planned, "launch"}
    for name, node in planned.items():
        cmd = services[name]["command"]
        assert cmd[0] == node.executable, name
        assert cmd[1] == "--ros-args"
        node_name, _ = _ros_params(cmd)
        assert node_name == name


def test_service_parameters_are_the_planned_ones() -> None:
    """Each service's parameters equal the launcher's plan; none is missing but the plant's
    model values, which the node takes from its ``preset``."""
    services = _compose()["services"]
    plant_fields = set(PlantParams.__dataclass_fields__)
    for name, node in _planned().items():
        _, params = _ros_params(services[name]["command"])
        for k, v in params.items():
            assert k in node.parameters, (name, k)
            assert v == node.parameters[k], (name, k, v, node.parameters[k])
        want = {k for k, v in node.parameters.items() if v != ""}
        if node.role == "plant":
            want -= plant_fields
        assert want <= set(params), (name, sorted(want - set(params)))


def test_dds_over_the_compose_network() -> None:
    """Every service: SUBNET discovery, one domain, one user-defined bridge network."""
    data = _compose()
    nets = data["networks"]
    for name, svc in data["services"].items():
        env = svc["environment"]
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET", name
        assert env["ROS_DOMAIN_ID"] == data["services"]["plant"]["environment"][
            "ROS_DOMAIN_ID"]
        assert svc["networks"] == ["rig"], name
    assert nets["rig"]["driver"] == "bridge"
    vols = data["services"]["recorder"]["volumes"]
    assert any(v.endswith(":/bags") for v in vols)


def _requirement_files(lines: list[str]) -> set[str]:
    """The ``-r FILE`` arguments of every install command among ``lines``."""
    out: set[str] = set()
    for line in lines:
        if "install" in line.lower() and " -r " in line:
            words = shlex.split(line.replace("\\", " "))
            out |= {w2 for w1, w2 in itertools.pairwise(words) if w1 == "-r"}
    return out


def test_image_installs_the_pinned_requirements_as_make() -> None:
    """The Dockerfile installs the requirements by ``make deps``, then runs ``make venv``;
    every requirement file that ``make`` installs is in the image first, and pinned."""
    make = (REPO / "Makefile").read_text()
    recipes = re.findall(r"^\$\((?:RUNTIME|DEPS)\):.*\n((?:\t.*\n)+)", make, re.M)
    assert len(recipes) == 2
    files = _requirement_files("".join(recipes).splitlines())
    assert {"requirements.txt", "requirements-torch.txt", "requirements-dev.txt"} <= files
    # make deps: every requirement file, nothing of the sources.
    assert re.search(r"^deps: \$\(DEPS\)$", make, re.M)
    # Join continuation lines: each RUN is one logical line.
    docker = DOCKERFILE.read_text().replace("\\\n", " ")
    lines = [x.strip() for x in docker.splitlines() if x.strip() and not x.startswith("#")]
    deps = next(i for i, x in enumerate(lines) if re.match(r"RUN make deps\b", x))
    copy_all = lines.index("COPY . .")
    venv = next(i for i, x in enumerate(lines) if re.match(r"RUN make venv\b", x))
    assert deps < copy_all < venv
    copied = " ".join(x for x in lines[:deps] if x.startswith("COPY ")).split()
    for f in [*files, "Makefile"]:
        assert f in copied, f"{f} is not in the image before make deps"
    # What make checks first (a C compiler) is in the image.
    assert "build-essential" in docker
    for f in files:
        for req in (REPO / f).read_text().splitlines():
            req = req.split("#")[0].strip()
            assert not req or "==" in req, f"{f}: {req!r} is not pinned"
    assert re.search(r"^UV_PIN := uv==\S+$", make, re.M), "uv itself is pinned"


@pytest.mark.timeout(600)
def test_compose_commands_run_the_demo(tmp_path: Path) -> None:
    """The services' commands, run as processes, make a complete recorded run."""
    data = _compose()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(next_domain_id()),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    bag = tmp_path / "bags" / "demo"
    bag.parent.mkdir()

    def local(arg: str) -> str:
        # What compose does: interpolate ${RUN:-demo}, unescape $$ for the shell.
        return arg.replace(BAG, str(bag)).replace("$$", "$")

    procs: dict[str, subprocess.Popen[bytes]] = {}
    try:
        for name, svc in data["services"].items():
            if name != "launch":
                log = (tmp_path / f"{name}.log").open("wb")
                procs[name] = subprocess.Popen([local(c) for c in svc["command"]], env=env,
                                               stdout=log, stderr=subprocess.STDOUT)
        launch = subprocess.run([local(c) for c in data["services"]["launch"]["command"]],
                                env=env, capture_output=True, text=True, timeout=300)
        assert launch.returncode == 0, launch.stderr
        assert procs["plant"].wait(timeout=400) == 0, (tmp_path / "plant.log").read_text()
        time.sleep(1.0)  # the last command and estimates reach the recorder
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
    assert procs["recorder"].returncode == 0, (tmp_path / "recorder.log").read_text()
    table = sample_table(read_run(bag))
    n = len(table["t"])
    assert n == resolve(scenario="closed_loop").scenario.n_samples(0.001)
    assert set(table["feedback"]) == {"nn_ff_opt"}
    for est in DEMO["estimators"]:
        assert f"{est}.ms" in table
