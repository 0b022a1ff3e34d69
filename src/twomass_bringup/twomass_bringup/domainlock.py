"""One graph per ROS domain on this machine, decided before DDS discovery could tell.

Two launchers on one domain see each other through DDS only once both have a node up,
which takes a second or more after the process starts (imports, discovery). A second
`twomass launch` started a moment after the first could look before the first one's
node exists, and both would start. So each launch also holds a lock file of its domain
on this machine from its first moment: a whole graph holds it exclusively, a part of a
run over several hosts (``--nodes``) shared, so the parts of one run on one machine
coexist. Other hosts are still found through DDS. The lock goes with the process, however
it ends (flock).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from twomass_common.errors import ConfigError

__all__ = ["busy_domain", "domain_lock"]

LOCK_DIR = Path("/tmp")
_held: set[str] = set()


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
    try:
        fd = os.open(LOCK_DIR / f"twomass-domain-{dom}.lock",
                     os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    except OSError:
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
