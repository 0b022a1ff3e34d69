"""The launcher's node processes: start each one, start again, find the dead, stop all.

Every process runs in its own session (the launcher decides the stop order) with its
output in a log file, and gets SIGTERM when the launcher goes away, however it ends.
A graph's shared process (``process: NAME``) runs several nodes in one
``twomass-nodes`` and counts as all of them.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import yaml

from twomass_bringup import forking
from twomass_bringup.graph import NodeLaunch
from twomass_common.errors import ConfigError

__all__ = ["STOP_TIMEOUT", "Proc", "Processes", "exit_text"]

STOP_TIMEOUT = 10.0  # s a node has to exit after SIGINT before it is killed


def exit_text(code: int) -> str:
    """A process's exit status in words: ``exit code 1``, ``killed by SIGKILL``."""
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


@dataclass
class Proc:
    """One started process: its node (or nodes), its command line and its log."""

    spec: NodeLaunch  # its node; a shared process: its plant, if any, else its first node
    popen: subprocess.Popen[bytes] | forking.Forked
    log: Path
    members: list[NodeLaunch] = field(default_factory=list)  # a shared process: its nodes
    argv: list[str] = field(default_factory=list)
    respawns: int = 0

    @property
    def required(self) -> bool:
        """Whether its death ends the run (a shared process: if any of its nodes is)."""
        return any(m.required for m in self.members or [self.spec])

    @property
    def fqns(self) -> list[str]:
        """The nodes this process runs."""
        return [m.fqn for m in self.members] or [self.spec.fqn]

    @property
    def label(self) -> str:
        """How messages name it: ``node /plant`` or ``process fast (nodes /plant, ...)``."""
        if not self.members:
            return f"node {self.spec.fqn}"
        return f"process {self.spec.process} (nodes {', '.join(self.fqns)})"

    def tail(self, n: int = 3) -> str:
        """The last ``n`` non-empty lines of the node's output."""
        try:
            lines = [ln for ln in self.log.read_text(errors="replace").splitlines()
                     if ln.strip()]
        except OSError:
            return ""
        return " | ".join(lines[-n:])


def _estimator_modules(nodes: list[NodeLaunch]) -> list[str]:
    """The project's modules behind the estimators of ``nodes`` (a plug-in's own code is
    not imported ahead: its import may fail, and that is its node's error to report)."""
    from twomass_estimators import registry

    names = {str(n.parameters.get("estimator", "")) for n in nodes if n.role == "estimator"}
    origins = [registry.origin(n) for n in sorted(names) if n in registry.available()]
    return [o.split(":")[0] for o in origins if o.startswith("twomass_estimators.")]


class Processes:
    """The node processes this host runs."""

    def __init__(self, local: list[NodeLaunch], run_dir: Path, say: Callable[[str], None],
                 env: dict[str, dict[str, str]] | None = None):
        self.local = local  # what this host starts
        self.env = env or {}  # extra environment of a process, by its (main) node's fqn
        self.run_dir = run_dir
        self.say = say
        self.procs: list[Proc] = []
        self.gone: list[Proc] = []  # processes not required that died during the run

    def prepare(self) -> None:
        """Have the fork server import what the node processes run, while the caller
        plans (``forking``)."""
        forking.warm([s.executable for s in self.local] +
                     ["twomass-nodes" for s in self.local if s.process],
                     _estimator_modules(self.local))

    def start(self) -> None:
        """Start every node process (own session: the launcher decides the stop order).

        The nodes of a shared process start together, where its first node is listed.
        """
        bin_dir = Path(sys.executable).parent
        pfiles: dict[str, Path] = {}
        for spec in self.local:
            pfile = pfiles[spec.fqn] = self.run_dir / f"{spec.name}.params.yaml"
            pfile.write_text(yaml.safe_dump({"/**": {"ros__parameters": spec.parameters}},
                                            sort_keys=False))
        started: set[str] = set()
        for spec in self.local:
            if not spec.process:
                argv = spec.argv(pfiles[spec.fqn], bin_dir)
                p = self._popen(argv, self.run_dir / f"{spec.name}.log", spec, [],
                                f"node {spec.fqn}")
                self.say(f"started {spec.fqn} ({Path(argv[0]).name}, pid {p.popen.pid})")
            elif spec.process not in started:
                started.add(spec.process)
                members = [m for m in self.local if m.process == spec.process]
                argv = [str(bin_dir / "twomass-nodes")]
                for m in members:
                    argv += ["--node", Path(m.executable).name, *m.ros_args(pfiles[m.fqn])]
                main = next((m for m in members if m.role == "plant"), members[0])
                p = self._popen(argv, self.run_dir / f"process_{spec.process}.log", main,
                                members, f"process {spec.process}")
                self.say(f"started {', '.join(p.fqns)} (process {spec.process}, "
                         f"twomass-nodes, pid {p.popen.pid})")

    def _popen(self, argv: list[str], log: Path, spec: NodeLaunch,
               members: list[NodeLaunch], what: str) -> Proc:
        """Start one process with its output in ``log``; ``what`` names it on failure."""
        extra = self.env.get(spec.fqn)
        target = forking.forkable(argv)
        popen: subprocess.Popen[bytes] | forking.Forked | None = None
        if target is not None:
            try:
                popen = forking.start(target, argv, log, {**os.environ, **(extra or {})})
            except (OSError, EOFError) as exc:  # the server died (killed, out of memory)
                self.say(f"{what}: fork server unavailable ({exc or type(exc).__name__}); "
                         "starting it with exec")
        if popen is None:
            popen = self._exec(argv, log, extra, what)
        proc = Proc(spec, popen, log, members, list(argv))
        self.procs.append(proc)
        return proc

    @staticmethod
    def _exec(argv: list[str], log: Path, extra: dict[str, str] | None,
              what: str) -> subprocess.Popen[bytes]:
        """Start ``argv`` with exec, its output in ``log``."""
        fh: IO[bytes] = open(log, "wb")  # noqa: SIM115  (the child keeps it)
        try:
            popen = subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=forking.die_with_parent,
                                     env={**os.environ, **extra} if extra else None)
        except OSError as exc:
            raise ConfigError(f"{what}: cannot start {argv[0]!r} ({exc.strerror})") from None
        finally:
            fh.close()
        return popen

    def pids(self) -> dict[str, int]:
        """The process id of every node started here, by its full name."""
        return {fqn: p.popen.pid for p in self.procs for fqn in p.fqns}

    def respawn(self, p: Proc) -> Proc:
        """Start a dead process again with the same command line (its log continues)."""
        self.procs.remove(p)
        new = self._popen(p.argv, p.log.with_suffix(f".{p.respawns + 1}.log"), p.spec,
                          p.members, p.label)
        new.respawns = p.respawns + 1
        return new

    def let_go(self, p: Proc) -> None:
        """Stop watching a dead process the run does not need."""
        self.procs.remove(p)
        self.gone.append(p)

    def dead(self, allow: str = "") -> Proc | None:
        """The first process that has exited (other than the one named ``allow``)."""
        for p in self.procs:
            if allow not in p.fqns and p.popen.poll() is not None:
                return p
        return None

    def lost(self) -> list[Proc]:
        """Processes not required by the run that have exited."""
        return [p for p in self.procs if not p.required and p.popen.poll() is not None]

    def stop(self) -> list[str]:
        """SIGINT every node still running, the recorder last; kill what does not exit."""
        late: list[str] = []
        # The others wait for the recorder to acknowledge their last samples before they
        # exit; stopped after them, it takes what it holds before it closes the bag.
        groups = [[p for p in self.procs if p.spec.role != "recorder"],
                  [p for p in self.procs if p.spec.role == "recorder"]]
        for group in groups:
            for p in group:
                if p.popen.poll() is None:
                    p.popen.send_signal(signal.SIGINT)
            end = time.monotonic() + STOP_TIMEOUT
            for p in group:
                try:
                    p.popen.wait(timeout=max(end - time.monotonic(), 0.1))
                except subprocess.TimeoutExpired:
                    p.popen.kill()
                    p.popen.wait()
                    late.append(p.spec.fqn)
        return late
