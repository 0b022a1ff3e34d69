"""The README's command examples run, in order, from an empty folder, as a user runs them.

Each ```sh block of README.md is a sequence of command lines, run with bash in one fresh
temporary folder with the venv's ``bin`` first on PATH and a ROS_DOMAIN_ID of this
test's own. Two kinds of line keep running until stopped, as a user stops them with
Ctrl-C: a ``twomass launch ... --keep-running`` (started in the background; the lines
after it in its block run against that graph) and ``twomass bag record`` (recorded in
the background until its block ends). Only for speed, some lines get extra options
that shorten the work but not what is run (``SHORTER``).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.conftest import REPO, next_domain_id
from tests.twomass_cli.report_checks import (
    every_step_wrote_its_files,
    html_is_self_contained,
    markdown_has_every_table_and_plot,
)

README = REPO / "README.md"
BIN = Path(sys.executable).parent
# (start of a command line, options appended; the first match only) so that the suite
# stays minutes long.
SHORTER = (
    ("twomass train ", "--restarts 1 --epochs 40"),
    ("twomass prune ", "--epochs 40 --tries 1"),
    # Each source on the node graph is a launch of its own: one source is enough here.
    ("twomass experiment fig10 --out fig10/ --graph", "--duration 0.5 --sources nn_ff_opt"),
    ("twomass experiment fig", "--duration 0.5 --sources true,none,nn_ff_opt"),
    ("twomass experiment robustness", "--duration 0.5 --estimators kalman,nn_cf_robust"),
    ("twomass bench estimators", "--samples 500 --repeats 1"),
)


def sh_blocks(text: str) -> list[list[str]]:
    """The command lines of every ```sh block (continuation lines joined, comments kept)."""
    blocks = []
    for body in re.findall(r"^```sh\n(.*?)^```", text, re.S | re.M):
        lines: list[str] = []
        for raw in body.replace("\\\n", " ").splitlines():
            line = raw.strip()
            if line and not line.startswith("#"):
                lines.append(line)
        blocks.append(lines)
    return blocks


def shortened(line: str) -> str:
    """``line`` with the options of SHORTER added before its comment."""
    cmd, hash_, comment = line.partition(" #")
    for start, extra in SHORTER:  # the first that matches
        if cmd.startswith(start):
            cmd = f"{cmd.rstrip()} {extra}"
            break
    if " --view" in cmd and "--view-port" not in cmd:
        # A port of its own: another test may hold the default one right now.
        cmd = f"{cmd.rstrip()} --view-port 0"
    return f"{cmd}  {hash_}{comment}" if hash_ else cmd


class Background:
    """A command that runs until stopped (SIGINT, as Ctrl-C), with its output kept."""

    def __init__(self, line: str, cwd: Path, env: dict[str, str]):
        self.line = line
        self.proc = subprocess.Popen(["bash", "-c", f"exec {line.split(' #')[0]}"], cwd=cwd,
                                     env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.out: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.out.append(line)

    def wait_for(self, text: str, timeout: float) -> None:
        """Until ``text`` appears in its output; fails if it ends or the time is up."""
        end = time.monotonic() + timeout
        while not any(text in x for x in self.out):
            assert self.proc.poll() is None, f"{self.line} ended:\n{''.join(self.out)}"
            assert time.monotonic() < end, f"{self.line}: no {text!r}:\n{''.join(self.out)}"
            time.sleep(0.2)

    def stop(self) -> int:
        """Ctrl-C, and its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self._reader.join(timeout=5)
        return code


def test_readme_blocks_are_found() -> None:
    """The README has the daily verbs in ```sh blocks (the parser sees them)."""
    lines = [x for b in sh_blocks(README.read_text()) for x in b]
    for verb in ("twomass simulate", "twomass launch", "twomass bag record", "twomass bag play",
                 "twomass bag info", "twomass train", "twomass prune", "twomass evaluate",
                 "twomass use", "twomass estimator list", "twomass estimator start",
                 "twomass estimator stop", "twomass estimator reload", "twomass experiment fig8",
                 "twomass experiment fig10", "twomass experiment robustness", "twomass report"):
        assert any(x.startswith(verb) for x in lines), verb
    assert shortened("twomass train --bag b --out m.json  # x") == \
        "twomass train --bag b --out m.json --restarts 1 --epochs 40   # x"


def test_readme_links_and_documentation_list() -> None:
    """Every linked file exists, and the documentation list names every docs/*.md page."""
    text = README.read_text()
    for target in re.findall(r"\]\(([^)#]+)\)", text):
        if not target.startswith(("http://", "https://")):
            assert (REPO / target).exists(), target
    tracked = subprocess.run(["git", "ls-files", "docs/*.md"], cwd=REPO, capture_output=True,
                             text=True, check=True).stdout.split()
    for page in tracked:
        assert f"]({page})" in text, f"README's documentation list lacks {page}"


@pytest.fixture(scope="module")
def readme_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder the README's examples ran in, in order, as a user runs them: once, for
    the tests below (``--dist loadfile`` keeps this module on one worker)."""
    folder = tmp_path_factory.mktemp("readme")
    run_readme(folder)
    return folder


@pytest.mark.timeout(3600)
def test_readme_examples_run(readme_folder: Path) -> None:
    """Every command line of the README's ```sh blocks exits 0, in order, in an empty folder."""
    # What the examples say they make.
    for made in ("run1", "run2", "run3", "run4", "run1.csv", "ff_w2_opt.json",
                 "eval/metrics.json", "fig8/table.md", "fig10/table.md", "report/report.html"):
        assert (readme_folder / made).exists(), made


def run_readme(folder: Path) -> None:
    """Run every ```sh block of the README in ``folder``; an AssertionError names the line
    that failed. Prints the slowest lines: where the minutes go."""
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(next_domain_id()))
    timings: list[tuple[float, str]] = []
    for block in sh_blocks(README.read_text()):
        graph: Background | None = None
        recorders: list[Background] = []
        try:
            for line in block:
                if "--keep-running" in line:
                    graph = Background(line, folder, env)
                    graph.wait_for("connected", timeout=300)
                    continue
                if line.startswith("twomass bag record"):
                    rec = Background(line, folder, env)
                    recorders.append(rec)
                    rec.wait_for("recording /twomass/measurement", timeout=300)
                    time.sleep(1.0)  # some samples into the bag
                    continue
                cmd = shortened(line)
                t0 = time.monotonic()
                proc = subprocess.run(["bash", "-c", cmd], cwd=folder, env=env,
                                      capture_output=True, text=True, timeout=1500)
                timings.append((time.monotonic() - t0, cmd))
                assert proc.returncode == 0, (f"README line failed ({proc.returncode}): "
                                              f"{cmd}\n{proc.stdout[-2000:]}\n"
                                              f"{proc.stderr[-3000:]}")
        finally:
            codes = [(r.line, r.stop(), "".join(r.out)) for r in recorders]
            if graph is not None:
                code = graph.stop()
                assert code == 0, f"{graph.line} ended with {code}:\n{''.join(graph.out)}"
        for line, code, out in codes:
            assert code == 0, f"{line} ended with {code}:\n{out}"
    for seconds, cmd in sorted(timings, reverse=True)[:8]:
        print(f"{seconds:6.1f} s  {cmd}")


@pytest.mark.timeout(3600)
@pytest.mark.parametrize("check", [every_step_wrote_its_files,
                                   markdown_has_every_table_and_plot, html_is_self_contained])
def test_the_report_the_readme_made(readme_folder: Path, check: Callable[[Path], None]) -> None:
    """``twomass report --quick --out report/`` of the README: its files, tables, page."""
    check(readme_folder / "report")

