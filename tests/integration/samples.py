"""Comparing runs: the graph against the offline simulator, column by column."""

from __future__ import annotations

from typing import Any

import numpy as np


def assert_same_samples(got: dict[str, Any], want: dict[str, Any], *, atol: float = 1e-9) -> None:
    """Two ``sample_table``s hold the same columns and the same samples within ``atol``."""
    assert set(got) == set(want)
    for col, ref in want.items():
        if col == "feedback":
            assert list(got[col]) == list(ref)
        else:
            np.testing.assert_allclose(np.asarray(got[col]), np.asarray(ref), rtol=0,
                                       atol=atol, err_msg=col)
