"""Feedback source names: the built-in ones and what an estimator's name may be."""

from __future__ import annotations

import pytest

from twomass_common.sources import FEEDBACK_BUILTIN, source_name_error
from twomass_sim import runconfig


@pytest.mark.parametrize("value", ["true", "none", "kalman", "nn_ff_opt", "A1_b"])
def test_valid_sources_have_no_error(value: str) -> None:
    """true, none and names of letters, digits and _ (a letter first) are sources."""
    assert source_name_error("feedback", value) == ""


@pytest.mark.parametrize("value", ["bad name!", "1abc", "", "_x", 3, None])
def test_invalid_sources_say_what_was_expected(value: object) -> None:
    """Anything else: one line naming the parameter, the value and what was expected."""
    why = source_name_error("feedback", value)
    assert why == (f"feedback = {value!r}: expected true, none or an estimator name "
                   "(letters, digits, _)")


def test_one_definition_of_the_builtin_sources() -> None:
    """runconfig re-exports the one tuple, it does not define its own."""
    assert FEEDBACK_BUILTIN == ("true", "none")
    assert runconfig.FEEDBACK_BUILTIN is FEEDBACK_BUILTIN
