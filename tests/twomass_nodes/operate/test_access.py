"""Who may change the rig through the viewer."""

from __future__ import annotations

import pytest

from twomass_nodes.operate.access import TOKEN_PARAMETER, Access, is_loopback


@pytest.mark.parametrize("host, loopback", [
    ("127.0.0.1", True), ("127.0.0.2", True), ("localhost", True), ("::1", True),
    ("[::1]", True), ("0.0.0.0", False), ("::", False), ("192.168.1.4", False),
    ("rig.example", False)])
def test_loopback(host: str, loopback: bool) -> None:
    """Only loopback addresses count as this machine alone."""
    assert is_loopback(host) is loopback


def test_loopback_allows_control_a_network_address_needs_the_flag() -> None:
    """Read-only on a network address unless control is allowed; the notice says so."""
    assert Access("127.0.0.1", allow_control=False).refusal(1, "set x") is None
    ro = Access("0.0.0.0", allow_control=False)
    assert ro.read_only and "read-only" in ro.notice()
    assert "set x refused: read-only viewer" in (ro.refusal(1, "set x") or "")
    assert Access("0.0.0.0", allow_control=True).refusal(1, "set x") is None


def test_token_unlocks_one_client() -> None:
    """A token unlocks the client that gave it, and no other; a wrong one nothing."""
    a = Access("0.0.0.0", allow_control=True, token="s3cret")
    assert TOKEN_PARAMETER in (a.refusal(1, "set x") or "")
    assert not a.unlock(1, "wrong") and not a.unlock(1, 42)
    assert a.unlock(1, "s3cret")
    assert a.refusal(1, "set x") is None
    assert a.refusal(2, "set x") is not None
    assert not Access("127.0.0.1", allow_control=False).unlock(1, "")
