"""A value typed on the command line (``twomass param set``), read as the parameter's type."""

from __future__ import annotations

import pytest

from twomass_common.errors import ConfigError
from twomass_nodes.paramclient import parse_value


@pytest.mark.parametrize(("text", "like", "expected"), [
    ("30", 1.0, 30.0),          # an integer typed for a float parameter stays a float
    ("0.02", 1.0, 0.02),
    ("kalman", "none", "kalman"),
    ("true", "none", "true"),   # a string parameter takes the text as typed
    ("true", False, True),
    ("[1, 2]", [0], [1, 2]),
    ("{unbalanced", "x", "{unbalanced"),  # no YAML at all: the text itself
])
def test_values_take_the_type_of_the_parameter(text: str, like: object,
                                               expected: object) -> None:
    assert parse_value(text, like) == expected


def test_an_alias_bomb_is_refused_in_one_line() -> None:
    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefgh", "bcdefghi", strict=True))
    with pytest.raises(ConfigError) as exc:
        parse_value(bomb, "x")
    assert "\n" not in str(exc.value) and len(str(exc.value)) < 300


def test_an_integer_of_a_thousand_digits_is_refused() -> None:
    with pytest.raises(ConfigError):
        parse_value("9" * 1000, 1)
