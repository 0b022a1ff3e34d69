"""Who may change the rig through the viewer: setting parameters, calling services, publishing.

On a loopback address only this machine reaches the server, and whoever is on it can run
``twomass param set`` as well: control is allowed. On any other address control needs
``allow_control``; without it the viewer is read-only and says so. With a ``token``, a
client must first prove it: set the parameter ``twomass.token`` to the token (from the
Parameters panel). The SDK's server offers no check of a connection's HTTP upgrade, so
the token unlocks control per client; what the topics show stays readable by whoever
reaches the port (``tls_cert``/``tls_key`` keep the token off the wire).
"""

from __future__ import annotations

import hmac
import ipaddress
import threading

__all__ = ["TOKEN_PARAMETER", "Access", "is_loopback"]

TOKEN_PARAMETER = "twomass.token"


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address (127.0.0.0/8, ::1) or ``localhost``."""
    host = host.strip().strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Access:
    """The viewer's control policy, and the clients that gave the token."""

    def __init__(self, host: str, *, allow_control: bool, token: str = "") -> None:
        """Control is allowed on loopback or with ``allow_control``."""
        self.loopback = is_loopback(host)
        self.control = self.loopback or allow_control
        self.token = token
        self._unlocked: set[int] = set()
        self._lock = threading.Lock()

    @property
    def read_only(self) -> bool:
        """No client may change anything."""
        return not self.control

    def notice(self) -> str:
        """What the viewer tells its clients (and stderr) about control; "" when open."""
        if not self.control:
            return ("read-only viewer: it listens on a network address without "
                    "--allow-control, so parameters, services and publishing are refused")
        if self.token:
            return (f"control needs the token: set the parameter {TOKEN_PARAMETER} to it "
                    "first (Parameters panel)")
        return ""

    def unlock(self, client: int, given: object) -> bool:
        """Client ``client`` offers ``given`` as the token; whether it matches."""
        ok = isinstance(given, str) and bool(self.token) and hmac.compare_digest(
            given.encode(), self.token.encode())
        if ok:
            with self._lock:
                self._unlocked.add(client)
        return ok

    def refusal(self, client: int, what: str) -> str | None:
        """Why ``client`` may not ``what`` (e.g. "set /controller.feedback"), or None."""
        if not self.control:
            return (f"{what} refused: read-only viewer (network address without "
                    "--allow-control)")
        if self.token:
            with self._lock:
                if client not in self._unlocked:
                    return (f"{what} refused: give the token first (set the parameter "
                            f"{TOKEN_PARAMETER})")
        return None
