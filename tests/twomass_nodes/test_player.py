"""The player's controls as parameters: each checked, a refusal naming why."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from tests.conftest import REPO
from twomass_nodes.player import MAX_RATE, Player, PlayOptions

BAG = REPO / "bags" / "step_kalman.bag"


@pytest.fixture
def player(ros_domain: int) -> Iterator[Player]:
    """A player of the shipped 1 s bag on a node of its own (not playing)."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    node = rclpy.create_node("twomass_player", context=ctx)
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    p = Player(node, ex, BAG, PlayOptions(keys=False))
    try:
        yield p
    finally:
        p.reader.close()
        node.destroy_node()
        ctx.try_shutdown()


def _set(player: Player, **values: Any) -> list[tuple[bool, str]]:
    from rclpy.parameter import Parameter

    res = player.node.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    return [(r.successful, r.reason) for r in res]


def test_good_controls_are_taken(player: Player) -> None:
    """rate, paused and a seek within the bag change the player at once."""
    assert _set(player, rate=4.0) == [(True, "")] and player.rate == 4.0
    assert _set(player, paused=True) == [(True, "")] and player.paused
    t = player.start_ns + 500_000_000
    assert _set(player, seek_to=t) == [(True, "")] and player._seek == t


@pytest.mark.parametrize("values, words", [
    ({"rate": 0.0}, "rate 0.0: expected a factor from 0.001"),
    ({"rate": MAX_RATE * 10}, "expected a factor"),
    ({"seek_to": 10**18}, "expected a log time from"),
])
def test_bad_controls_are_refused_naming_why(player: Player, values: dict[str, Any],
                                             words: str) -> None:
    """Out of range: refused with the bounds, and nothing changes."""
    rate, seek = player.rate, player._seek
    [(ok, why)] = _set(player, **values)
    assert not ok and words in why
    assert (player.rate, player._seek) == (rate, seek)
