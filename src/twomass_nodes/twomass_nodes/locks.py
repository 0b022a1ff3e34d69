"""Lock files that decide on this machine what DDS discovery decides too late.

Two launchers on one domain see each other through DDS only once both have a node up,
which takes a second or more after the process starts (imports, discovery). A second
`twomass launch` started a moment after the first could look before the first one's
node exists, and both would start. So each launch also holds a lock file of its domain
on this machine from its first moment: a whole graph holds it exclusively, a part of a
run over several hosts (``--nodes``) shared, so the parts of one run on one machine
coexist. The same goes for `twomass estimator start`: two at once would both find no
node of that name. Its lock of the name is handed to the estimator process, which holds
it while it lives. A lock goes with its process, however that ends (flock), and a node
started into a run reads from the domain's lock, at once, that its launcher is gone.
Other hosts are still found through DDS.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Iterator
from pathlib import Path

from twomass_common.errors import ConfigError

__all__ = ["busy_domain", "domain_held", "domain_lock", "estimator_ended", "estimator_lock",
           "started_estimators"]

LOCK_DIR = Path("/tmp")
_held: set[str] = set()


def _open(name: str, *, create: bool = True) -> int | None:
    """A descriptor of lock file ``name`` (never through a symlink), or None."""
    flags = os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC | (os.O_CREAT if create else 0)
    try:
        return os.open(LOCK_DIR / name, flags, 0o666)
    except OSError:
        return None


def busy_domain(dom: str, found: list[str]) -> str:
    """The refusal when another graph runs on this domain, with how to pick another."""
    other = (int(dom) + 1) % 233 if dom.isdigit() else 1
    return (f"another twomass graph is running on ROS_DOMAIN_ID={dom} (found "
            f"{', '.join(found[:4])}); stop it, or give this run a domain of its own, "
            f"e.g. ROS_DOMAIN_ID={other} twomass launch ...")


@contextlib.contextmanager
def domain_lock(dom: str, *, whole_graph: bool) -> Iterator[None]:
    """Hold this machine's lock of domain ``dom`` for the block (re-entrant per process).

    Raises ConfigError (the ``busy_domain`` refusal) when another launch holds it in a
    way that excludes this one. Where no lock file can be made, discovery alone decides.
    """
    if dom in _held or not dom.isdigit():
        yield
        return
    fd = _open(f"twomass-domain-{dom}.lock")
    if fd is None:
        yield
        return
    try:
        try:
            fcntl.flock(fd, (fcntl.LOCK_EX if whole_graph else fcntl.LOCK_SH) | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(busy_domain(dom, ["another twomass launch on this machine"])
                              ) from None
        _held.add(dom)
        try:
            yield
        finally:
            _held.discard(dom)
    finally:
        os.close(fd)


def domain_held(dom: str) -> bool | None:
    """Whether a launch on this machine holds domain ``dom`` now; None: none ever did."""
    fd = _open(f"twomass-domain-{dom}.lock", create=False) if dom.isdigit() else None
    if fd is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True  # a whole graph, or parts of a run, hold it
    finally:
        os.close(fd)
    return False


def _estimator_lock_file(dom: str, name: str) -> str:
    return f"twomass-domain-{dom}-estimator-{name}.lock"


def estimator_lock(dom: str, name: str) -> int | None:
    """Hold this machine's lock of estimator ``name`` on domain ``dom``; its descriptor.

    The caller hands the descriptor (inheritable) to the estimator's process and closes
    its own copy: the lock then lives exactly as long as that process. None where no lock
    file can be made (discovery alone decides). Raises ConfigError when it is held.
    """
    fd = _open(_estimator_lock_file(dom, name)) if dom.isdigit() else None
    if fd is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ConfigError(f"estimator {name} runs already on ROS_DOMAIN_ID={dom} (started "
                          "on this machine): 'twomass estimator reload "
                          f"{name} --model FILE' replaces its model") from None
    os.set_inheritable(fd, True)
    return fd


def estimator_ended(dom: str, name: str, timeout: float) -> bool:
    """Wait until no process on this machine holds the lock of estimator ``name``: the
    process that `twomass estimator start` made has ended. True at once for an estimator
    no start made (a graph's own); False if it still runs after ``timeout`` s."""
    fd = _open(_estimator_lock_file(dom, name), create=False) if dom.isdigit() else None
    if fd is None:
        return True
    try:
        end = time.monotonic() + timeout
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if time.monotonic() > end:
                    return False
                time.sleep(0.05)
                continue
            fcntl.flock(fd, fcntl.LOCK_UN)
            return True
    finally:
        os.close(fd)


def started_estimators(dom: str) -> list[str]:
    """The estimators that `twomass estimator start` runs on this machine on domain
    ``dom`` now (their processes hold their locks)."""
    if not dom.isdigit():
        return []
    prefix, suffix = _estimator_lock_file(dom, "*").split("*")
    out = []
    for path in sorted(LOCK_DIR.glob(prefix + "*" + suffix)):
        fd = _open(path.name, create=False)
        if fd is None:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            out.append(path.name[len(prefix):-len(suffix)])
        finally:
            os.close(fd)
    return out
