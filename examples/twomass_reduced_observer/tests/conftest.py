"""The example's source on sys.path, and a throw-away install of it for entry-point tests.

The math is imported from the source tree, so these tests need no installed copy. The
tests that go through ``twomass`` get the package pip-installed into a temporary folder
(``--target``, nothing else touched) and run the CLI with ``PYTHONPATH`` set to it, so
that the registry finds the entry point in that folder's ``.dist-info`` and this test
process's registry never sees it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
if str(PKG) not in sys.path:
    sys.path.insert(0, str(PKG))


def install_to(target: Path, work: Path) -> None:
    """pip-install the example (no dependencies) into ``target``, building in ``work``."""
    # A copy, so the build leaves no build/ or .egg-info in the source tree.
    src = work / "src"
    shutil.copytree(PKG, src, ignore=shutil.ignore_patterns(
        "build", "*.egg-info", "__pycache__", ".pytest_cache", "tests"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--disable-pip-version-check",
                    "--no-deps", "--no-build-isolation", "--no-index", "--target",
                    str(target), str(src)], check=True, capture_output=True, text=True,
                   timeout=300)


@pytest.fixture(scope="session")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """Environment for ``twomass`` subprocesses that see the example as installed."""
    target = tmp_path_factory.mktemp("site")
    install_to(target, tmp_path_factory.mktemp("build"))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(target), *filter(None, [env.get("PYTHONPATH")])])
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    yield env

