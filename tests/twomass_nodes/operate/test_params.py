"""Names of the run's parameters in Foxglove: NODE.NAME."""

from __future__ import annotations

import array

from twomass_nodes.operate.params import split_name, to_foxglove


def test_split_name() -> None:
    """The node's full name, then the parameter's (which may hold dots itself)."""
    assert split_name("/controller.feedback") == ("/controller", "feedback")
    assert split_name("/ns/plant.a.b") == ("/ns/plant", "a.b")
    for bad in ("controller.feedback", "/controller", "/controller.", "/.x", ""):
        assert split_name(bad) is None, bad


def test_values_keep_their_types() -> None:
    """A float stays a float (even a whole one), arrays become lists."""
    p = to_foxglove("/controller.w0", 2.0)
    assert p.get_value() == 2.0 and isinstance(p.get_value(), float)
    assert to_foxglove("/x.k", 3).get_value() == 3
    assert to_foxglove("/x.v", array.array("d", [1.0, 2.5])).get_value() == [1.0, 2.5]
    assert to_foxglove("/x.s", "kalman").get_value() == "kalman"
