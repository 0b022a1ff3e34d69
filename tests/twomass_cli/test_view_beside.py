"""The viewer beside a run (``--view``): a viewer that ends hung is started again."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

from twomass_cli import cmd_view
from twomass_nodes.viewer import HUNG_EXIT

# Stands in for the viewer: the first start ends as a hung viewer does, the next one
# stays until SIGINT and leaves a mark that it was stopped.
FAKE = """
import signal, sys, time
from pathlib import Path
runs = Path(sys.argv[1])
def stop(*_):
    runs.write_text(runs.read_text() + " stopped")
    sys.exit(0)
signal.signal(signal.SIGINT, stop)
n = len(runs.read_text().split()) if runs.exists() else 0
runs.write_text(runs.read_text() + " start" if runs.exists() else "start")
if n == 0:
    time.sleep(0.2)
    sys.exit({code})
while True:
    time.sleep(0.05)
"""


def test_a_hung_viewer_is_started_again_and_the_last_one_stopped_at_the_end(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    script, runs = tmp_path / "fake_viewer.py", tmp_path / "runs"
    script.write_text(FAKE.format(code=HUNG_EXIT))
    monkeypatch.setattr(cmd_view, "VIEWER_COMMAND", (sys.executable, str(script), str(runs)))
    with cmd_view.viewer_beside("127.0.0.1", 8765):
        end = time.monotonic() + 10.0
        while not runs.exists() or runs.read_text().split().count("start") < 2:
            assert time.monotonic() < end, "the hung viewer was not started again"
            time.sleep(0.05)
    assert runs.read_text().split() == ["start", "start", "stopped"]
    assert "the viewer hung and is started again on port 8765" in capsys.readouterr().err


def test_a_viewer_that_ends_otherwise_is_not_started_again(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    script, runs = tmp_path / "fake_viewer.py", tmp_path / "runs"
    script.write_text(FAKE.format(code=2))  # a bad parameter, say: its own line said why
    monkeypatch.setattr(cmd_view, "VIEWER_COMMAND", (sys.executable, str(script), str(runs)))
    with cmd_view.viewer_beside("127.0.0.1", 8765):
        time.sleep(1.5)
    assert runs.read_text().split() == ["start"]
