"""colcon builds ros_ws/ from the sources in place, and what it installs runs on its own."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import sysconfig
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
WS_SRC = REPO / "ros_ws" / "src"
COLCON = Path(sys.executable).parent / "colcon"
PACKAGES = ["twomass_common", "twomass_bags", "twomass_plant", "twomass_control",
            "twomass_estimators", "twomass_sim", "twomass_nodes", "twomass_bringup",
            "twomass_cli", "twomass_testing"]
PYVER = f"python{sys.version_info.major}.{sys.version_info.minor}"
NODE_EXECUTABLES = ["twomass-plant", "twomass-reference", "twomass-controller",
                    "twomass-estimator", "twomass-recorder", "twomass-nodes"]
BUILT_IN_ESTIMATORS = {"nn_ff", "nn_cf", "nn_ff_opt", "linear", "kalman", "luenberger"}


@dataclass(frozen=True)
class Build:
    """A finished ``colcon build`` in a temporary folder."""

    root: Path
    install: Path
    proc: subprocess.CompletedProcess[str]

    def site(self, pkg: str) -> Path:
        """The site-packages folder of one installed package."""
        return self.install / pkg / "lib" / PYVER / "site-packages"

    def env(self) -> dict[str, str]:
        """Environment that sees the install tree and the venv's third-party libraries only."""
        env = {k: v for k, v in os.environ.items()
               if k not in ("PYTHONPATH", "TWOMASS_GRAPHS", "AMENT_PREFIX_PATH")}
        # The venv's site-packages for numpy, rosbags... but, run with ``python -S``, none of
        # its .pth files: those are what put the editable source folders on sys.path.
        paths = [str(self.site(p)) for p in PACKAGES] + [sysconfig.get_paths()["purelib"]]
        env["PYTHONPATH"] = os.pathsep.join(paths)
        env["PYTHONNOUSERSITE"] = "1"
        return env


def _failed_logs(log_base: Path) -> str:
    """The build output of every package colcon logged, for the failure message."""
    out = []
    for f in sorted((log_base / "latest_build").glob("*/stdout_stderr.log")):
        text = f.read_text(errors="replace")
        if text.strip():
            out.append(f"--- {f.parent.name}\n{text[-3000:]}")
    return "\n".join(out)


@pytest.fixture(scope="module")
def build(tmp_path_factory: pytest.TempPathFactory) -> Build:
    """``colcon build`` of ros_ws/src into a temporary build, install and log base."""
    assert COLCON.exists(), f"{COLCON} missing: requirements-dev.txt installs colcon"
    root = tmp_path_factory.mktemp("colcon")
    env = {k: v for k, v in os.environ.items()
           if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH")}
    cmd = [str(COLCON), "--log-base", str(root / "log"), "build",
           "--base-paths", str(WS_SRC),
           "--build-base", str(root / "build"), "--install-base", str(root / "install"),
           "--event-handlers", "console_direct-", "console_start_end-"]
    proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True,
                          timeout=600, check=False)
    assert proc.returncode == 0, (f"colcon build failed ({proc.returncode}):\n{proc.stdout}\n"
                                  f"{proc.stderr}\n{_failed_logs(root / 'log')}")
    return Build(root, root / "install", proc)


def _extensions(pkg: str) -> list[str]:
    """Dotted names of the C extensions a package's setup.py declares."""
    tree = ast.parse((REPO / "src" / pkg / "setup.py").read_text(encoding="utf-8"))
    return [n.args[0].value for n in ast.walk(tree)
            if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Extension"
            and n.args and isinstance(n.args[0], ast.Constant)]


def test_workspace_src_is_the_source_tree() -> None:
    """ros_ws/src is a relative symlink to src/, so colcon builds the sources in place."""
    assert WS_SRC.is_symlink()
    assert os.readlink(WS_SRC) == "../src"
    assert sorted(p.name for p in WS_SRC.iterdir() if (p / "package.xml").exists()) == \
        sorted(PACKAGES)


def test_build_installs_every_package(build: Build) -> None:
    """Each package gets its package.xml, its ament index marker and its Python tree."""
    for pkg in PACKAGES:
        share = build.install / pkg / "share"
        assert (share / pkg / "package.xml").read_bytes() == \
            (REPO / "src" / pkg / "package.xml").read_bytes()
        assert (share / "ament_index" / "resource_index" / "packages" / pkg).is_file()
        assert (build.site(pkg) / pkg / "__init__.py").is_file(), f"{pkg} not installed"
        assert list(build.site(pkg).glob(f"{pkg}-*.egg-info")), f"{pkg}: no metadata"


def test_build_compiles_the_c_kernels(build: Build) -> None:
    """Every Extension in a setup.py (the plant's kernel at least) is built into the tree."""
    built = {}
    for pkg in PACKAGES:
        for ext in _extensions(pkg):
            *parts, name = ext.split(".")
            found = list((build.site(pkg).joinpath(*parts)).glob(f"{name}.*.so"))
            built[ext] = found
    assert "twomass_plant._kernels" in built
    missing = [ext for ext, found in built.items() if not found]
    assert not missing, f"extensions not built: {missing}"


def test_build_installs_the_executables(build: Build) -> None:
    """The node executables and ``twomass`` are in the packages' bin folders."""
    for exe in NODE_EXECUTABLES:
        assert os.access(build.install / "twomass_nodes" / "bin" / exe, os.X_OK), exe
    assert os.access(build.install / "twomass_cli" / "bin" / "twomass", os.X_OK)


def test_package_data_is_installed(build: Build) -> None:
    """Graph files and every shipped model file are inside the installed packages."""
    src = REPO / "src"
    for pkg, folder, pattern in (("twomass_bringup", "graphs", "*.yaml"),
                                 ("twomass_estimators", "models", "**/*.json")):
        shipped = {p.relative_to(src / pkg / pkg)
                   for p in (src / pkg / pkg / folder).glob(pattern)}
        installed = {p.relative_to(build.site(pkg) / pkg)
                     for p in (build.site(pkg) / pkg / folder).glob(pattern)}
        assert shipped, f"nothing shipped in {pkg}/{folder}"
        assert installed == shipped


_PROBE = textwrap.dedent("""
    import json, sys
    from importlib import metadata
    import twomass_bringup
    from twomass_bringup.graph import find_graph
    from twomass_estimators import registry

    est = registry.create("nn_ff", preset="rig")
    w2, ms = est.step(0.1, 0.2)
    dist = metadata.distribution("twomass_estimators")
    print(json.dumps({
        "sys_path": sys.path,
        "bringup": twomass_bringup.__file__,
        "default_graph": str(find_graph("default")),
        "estimators": registry.available(),
        "origin": registry.origin("nn_ff"),
        "metadata": str(dist.locate_file("")),
        "groups": sorted({ep.group for ep in dist.entry_points}),
        "step": [w2, ms],
    }))
""")


def test_installed_code_runs_without_the_sources(build: Build) -> None:
    """From the install tree alone: the default graph, the shipped models, the estimators."""
    proc = subprocess.run([sys.executable, "-S", "-c", _PROBE], cwd=build.root,
                          env=build.env(), capture_output=True, text=True, timeout=120,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    src = str(REPO / "src")
    assert not [p for p in got["sys_path"] if p.startswith(src)]
    assert Path(got["bringup"]).is_relative_to(build.install / "twomass_bringup")
    assert Path(got["default_graph"]) == \
        build.site("twomass_bringup") / "twomass_bringup" / "graphs" / "default.yaml"
    assert BUILT_IN_ESTIMATORS <= set(got["estimators"])
    assert got["origin"] == "twomass_estimators.neural.register:nn_ff"
    # The entry points come from the installed metadata, not the venv's editable one.
    assert Path(got["metadata"]) == build.site("twomass_estimators")
    assert "twomass.estimators" in got["groups"]
    assert all(isinstance(v, float) and abs(v) < 10 for v in got["step"])


def test_installed_twomass_simulates(build: Build) -> None:
    """The installed ``twomass`` runs the closed loop with the C kernel and shipped models."""
    out = build.root / "run"
    exe = build.install / "twomass_cli" / "bin" / "twomass"
    proc = subprocess.run([sys.executable, "-S", str(exe), "simulate", "--scenario", "step",
                           "--plant", "rig", "--estimators", "nn_ff,kalman", "--out", str(out)],
                          cwd=build.root, env=build.env(), capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert (out / "metadata.yaml").is_file()
    assert "/twomass/estimate/nn_ff" in proc.stdout
    bad = subprocess.run([sys.executable, "-S", str(exe), "simulate", "--scenario", "nope",
                          "--out", str(build.root / "bad")], cwd=build.root, env=build.env(),
                         capture_output=True, text=True, timeout=120, check=False)
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1
