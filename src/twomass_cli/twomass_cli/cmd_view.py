"""``twomass view``: the running graph live in Foxglove (a Foxglove WebSocket server),
shown and operated (parameters, estimator verbs, a setpoint; docs/view.md).

Also the ``--view`` option of ``twomass launch`` and ``twomass bag play``: the viewer
then runs as a process of its own beside the graph or the player, started before and
stopped after them (docs/view.md).
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import errno
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator

from twomass_cli.examples import example

__all__ = ["DEFAULT_PORT", "add_view_options", "check_address", "register", "viewer_beside"]

DEFAULT_PORT = 8765  # Foxglove's default for a WebSocket connection
_STOP_TIMEOUT = 5.0  # s the viewer has to exit after SIGINT before it is killed
_RESTART_POLL = 0.5  # s between two looks whether the viewer beside a run has ended
VIEWER_COMMAND = (sys.executable, "-m", "twomass_nodes.viewer")


def check_address(host: str, port: int, option: str = "--port") -> None:
    """Refuse a port out of range, an empty host, or a port something already listens on."""
    from twomass_common.errors import ConfigError

    if not 0 <= port <= 65535:
        raise ConfigError(f"{option} {port}: expected a TCP port from 0 to 65535 (0: any "
                          f"free port; default {DEFAULT_PORT})")
    if not host.strip():
        raise ConfigError("--host '': expected an address to listen on, e.g. 127.0.0.1")
    try:
        socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError):
        raise ConfigError(f"--host {host}: not an address or host name this machine can "
                          "listen on (expected e.g. 127.0.0.1)") from None
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        # As the server will: a connection of a previous viewer in TIME_WAIT is no clash.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            if exc.errno in (errno.EADDRNOTAVAIL, errno.EAFNOSUPPORT) or port == 0:
                raise ConfigError(f"--host {host}: cannot listen there ({exc.strerror}); "
                                  "expected an address of this machine, e.g. "
                                  "127.0.0.1") from None
            raise ConfigError(f"{option} {port}: cannot listen on {host}:{port} "
                              f"({exc.strerror}); expected a free port, e.g. "
                              f"{option} {port + 1}") from None


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the CLI goes away, however it ends (Linux)."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


@contextlib.contextmanager
def viewer_beside(host: str, port: int, *, playback: tuple[int, int] | None = None
                  ) -> Iterator[None]:
    """Run the viewer as its own process for the duration of the block.

    Its own session: Ctrl-C reaches the CLI, which stops the viewer after the run, so a
    client sees the run to its end. ``playback``: the played bag's (start, end) log
    times [ns], for the timeline of ``bag play --view``. A viewer that ends hung
    (``twomass_nodes.viewer.HUNG_EXIT``) is started again on the same port, and the
    clients reconnect; the run never waited for it.
    """
    argv = [*VIEWER_COMMAND, "--ros-args", "-p", f"host:={host}", "-p", f"port:={port}"]
    if playback is not None:
        argv += ["-p", f"playback_start:={playback[0]}", "-p", f"playback_end:={playback[1]}"]

    def start() -> subprocess.Popen[bytes]:
        return subprocess.Popen(argv, stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=_die_with_parent)

    procs = [start()]
    done = threading.Event()

    def watch() -> None:
        # This thread starts the later viewers and stops the last one: a viewer's
        # parent-death signal follows the thread that started it.
        while not done.wait(_RESTART_POLL):
            code = procs[-1].poll()
            if code is None:
                continue
            from twomass_nodes.viewer import HUNG_EXIT

            if code != HUNG_EXIT:
                break  # ended for another reason (its own message said why)
            print("twomass: the viewer hung and is started again on port "
                  f"{port}", file=sys.stderr, flush=True)
            procs.append(start())
        done.wait()
        _stop(procs[-1])

    watcher = threading.Thread(target=watch, name="viewer-beside", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        watcher.join()


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGINT, then SIGKILL after ``_STOP_TIMEOUT``."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=_STOP_TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def add_view_options(p: argparse.ArgumentParser) -> None:
    """``--view`` and ``--view-port`` of a command that runs or plays a graph."""
    p.add_argument("--view", action="store_true", help="also serve the topics to Foxglove "
                   "(a Foxglove WebSocket server on 127.0.0.1, see twomass view)")
    p.add_argument("--view-port", type=int, default=DEFAULT_PORT, metavar="PORT",
                   help=f"port of that server (default {DEFAULT_PORT})")


def _run(args: argparse.Namespace) -> int:
    import os

    from twomass_common.errors import ConfigError
    from twomass_nodes import viewer
    from twomass_nodes.operate.access import is_loopback

    check_address(args.host, args.port)
    if (args.tls_cert is None) != (args.tls_key is None):
        raise ConfigError("--tls-cert and --tls-key go together (expected both PEM files)")
    for option, path in (("--tls-cert", args.tls_cert), ("--tls-key", args.tls_key)):
        if path is not None and not os.path.isfile(path):
            raise ConfigError(f"{option} {path}: no such file (expected a PEM file)")
    if args.token is None:
        args.token = os.environ.get(viewer.TOKEN_ENV) or None  # unseen by ps
    if args.token is not None and not args.token.strip():
        raise ConfigError("--token '': expected a secret string (e.g. from 'openssl rand "
                          "-hex 16')")
    if args.host.strip() in ("0.0.0.0", "::", "[::]"):
        print(f"twomass view: warning: --host {args.host} serves every network interface: "
              "anyone who reaches this machine sees the graph's topics"
              + ("" if args.tls_cert else " (use --tls-cert/--tls-key to encrypt them)"),
              file=sys.stderr, flush=True)
    if not is_loopback(args.host) and args.allow_control and args.token is None:
        print("twomass view: warning: --allow-control without --token: anyone who reaches "
              "this machine can change the rig's parameters and estimators",
              file=sys.stderr, flush=True)
    argv = ["twomass-viewer", "--ros-args", "-p", f"host:={args.host}",
            "-p", f"port:={args.port}"]
    for key, on in (("allow_control", args.allow_control),
                    ("allow_publish", args.allow_publish)):
        if on:
            argv += ["-p", f"{key}:=true"]
    for key, path in (("tls_cert", args.tls_cert), ("tls_key", args.tls_key)):
        if path is not None:
            argv += ["-p", f"{key}:={os.path.abspath(path)}"]
    if args.token is not None:
        # The environment, not a ROS parameter: any node of the domain reads parameters.
        os.environ[viewer.TOKEN_ENV] = args.token
    return viewer.main(argv)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``view``."""
    p = sub.add_parser("view", help="serve the running graph to Foxglove (a Foxglove "
                       "WebSocket server) until Ctrl-C: its topics, every node's "
                       "parameters, the estimator verbs as services")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default "
                   "127.0.0.1; 0.0.0.0 for every interface)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"TCP port (default {DEFAULT_PORT}; 0: any free port)")
    p.add_argument("--allow-control", action="store_true", help="on an address other than "
                   "loopback, let clients set parameters, call services and publish "
                   "(default there: read-only)")
    p.add_argument("--allow-publish", action="store_true", help="let a client publish "
                   "/twomass/reference, a manual speed setpoint (real-time runs)")
    p.add_argument("--token", default=None, help="a client must set the parameter "
                   "twomass.token to this before it may change anything (or the "
                   "environment variable TWOMASS_VIEW_TOKEN, which ps does not show)")
    p.add_argument("--tls-cert", default=None, metavar="PEM", help="serve wss:// with this "
                   "certificate (with --tls-key)")
    p.add_argument("--tls-key", default=None, metavar="PEM", help="the certificate's "
                   "private key (PKCS#8 PEM)")
    example(p, f"twomass view          # then open ws://127.0.0.1:{DEFAULT_PORT} in Foxglove",
            "twomass launch --scenario closed_loop --keep-running --view   # the same, "
            "started with the graph",
            "twomass view --host 0.0.0.0 --allow-control --token \"$(openssl rand -hex 16)\"")
    p.set_defaults(func=_run)
