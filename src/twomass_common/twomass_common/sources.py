"""Feedback sources: what may feed w2 and ms back to the speed controller."""

from __future__ import annotations

import re
from typing import Final

__all__ = ["FEEDBACK_BUILTIN", "NONE", "TRUE", "source_name_error"]

TRUE: Final = "true"  # the plant's true state
NONE: Final = "none"  # no feedback: the classical PI (k1 = k2 = 0)
# Feedback sources that are not estimators; every other source is an estimator's name.
FEEDBACK_BUILTIN: Final = (TRUE, NONE)
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def source_name_error(param: str, value: object) -> str:
    """Why ``value`` is no feedback source (true, none or an estimator name); '' if it is."""
    if not isinstance(value, str) or not (value in FEEDBACK_BUILTIN or _NAME.match(value)):
        return (f"{param} = {value!r}: expected true, none or an estimator name "
                "(letters, digits, _)")
    return ""
