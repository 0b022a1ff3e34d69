"""Real processes of a test: a launched graph or single node executables."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

__all__ = ["GraphProcess", "NodeProcess", "bin_dir", "process_alive", "wait_ended"]


def bin_dir() -> Path:
    """Where the twomass executables are: beside this interpreter."""
    return Path(sys.executable).parent


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` still runs (a zombie counts as ended)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_ended(pids: list[int], timeout: float) -> list[int]:
    """Wait up to ``timeout`` s for the processes ``pids`` to end; those still running."""
    end = time.monotonic() + timeout
    while any(process_alive(p) for p in pids) and time.monotonic() < end:
        time.sleep(0.05)
    return [p for p in pids if process_alive(p)]


def _printed_pid(line: str) -> int:
    """The pid in a launcher line "started NODE (..., pid N)"."""
    return int(line.rsplit("pid ", 1)[1].split(")")[0])


class _Process:
    """A child process whose output is collected line by line in the background."""

    def __init__(self, argv: list[str], env: dict[str, str], cwd: Path | None) -> None:
        self.argv = argv
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, text=True, env=env, cwd=cwd,
                                     start_new_session=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    @property
    def pid(self) -> int:
        """The process id."""
        return self.proc.pid

    @property
    def output(self) -> str:
        """Everything the process printed so far (stdout and stderr)."""
        return "\n".join(self.lines)

    def wait_for_line(self, text: str, timeout: float) -> str:
        """Wait until a line containing ``text`` was printed; AssertionError on timeout."""
        end = time.monotonic() + timeout
        seen = 0
        while time.monotonic() < end:
            for line in self.lines[seen:]:
                if text in line:
                    return line
            seen = len(self.lines)
            if self.proc.poll() is not None and seen == len(self.lines):
                self._reader.join(timeout=1.0)
                if not any(text in ln for ln in self.lines):
                    raise AssertionError(f"{self.argv[0]} ended ({self.proc.returncode}) "
                                         f"before printing {text!r}:\n{self.output}")
            time.sleep(0.02)
        raise AssertionError(f"{text!r} not printed within {timeout:g} s:\n{self.output}")

    def wait(self, timeout: float) -> int:
        """Wait for the process to end by itself; its exit code."""
        code = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=2.0)
        return code

    def stop(self, timeout: float = 30.0) -> int:
        """SIGINT (as Ctrl-C does), then SIGKILL if it does not end; its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._reader.join(timeout=2.0)
        return self.proc.returncode

    def kill(self) -> None:
        """SIGKILL the process (and what it started in its session)."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


class GraphProcess(_Process):
    """``twomass launch ...`` as a user runs it."""

    def __init__(self, args: list[str], env: dict[str, str], cwd: Path | None = None) -> None:
        """Start ``twomass launch ARGS``."""
        super().__init__([str(bin_dir() / "twomass"), "launch", *args], env, cwd)

    def pid_of(self, node: str) -> int:
        """The pid the launcher printed for ``node`` (e.g. /controller)."""
        for line in self.lines:
            if f"started {node} (" in line:
                return _printed_pid(line)
        raise AssertionError(f"no pid printed for {node}:\n{self.output}")

    def node_pids(self) -> list[int]:
        """The pids of every node process the launcher printed it started."""
        return [_printed_pid(line) for line in self.lines
                if line.removeprefix("twomass launch: ").startswith("started ")
                and "pid " in line]

    def kill(self, timeout: float = 20.0) -> None:
        """SIGKILL the launcher, then wait until its nodes ended too.

        The nodes run in sessions of their own and get SIGTERM when the launcher dies;
        until they have shut down they are still a graph on the domain, and a run
        launched at once would be refused as a second one.
        """
        pids = self.node_pids()
        super().kill()
        left = wait_ended(pids, timeout)
        assert not left, f"node processes {left} outlived their killed launcher by {timeout:g} s"

    def wait_connected(self, timeout: float = 120.0) -> None:
        """Wait until the whole graph is connected and the run began."""
        self.wait_for_line(" connected (", timeout)


class NodeProcess(_Process):
    """One node executable (``twomass-estimator``, ...) with its ``--ros-args``."""

    def __init__(self, executable: str, ros_args: list[str], env: dict[str, str],
                 cwd: Path | None = None) -> None:
        """Start ``EXECUTABLE --ros-args ROS_ARGS``."""
        exe = executable if os.sep in executable else str(bin_dir() / executable)
        super().__init__([exe, "--ros-args", *ros_args], env, cwd)
