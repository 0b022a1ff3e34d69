"""The estimate's frame_id: configuration and validity, and back."""

from __future__ import annotations

from twomass_common import topics


def test_valid_estimate_keeps_todays_frame_id() -> None:
    """A valid estimate's frame_id is unchanged ("" or the configuration number)."""
    assert topics.estimate_frame("", True) == ""
    assert topics.estimate_frame("2", True) == "2"


def test_not_valid_estimate_is_marked_and_read_back() -> None:
    """A not-valid estimate carries the suffix; splitting gives the model and False."""
    for model in ("", "3"):
        frame = topics.estimate_frame(model, False)
        assert frame.endswith(topics.ESTIMATE_NOT_VALID)
        assert topics.split_estimate_frame(frame) == (model, False)
        assert topics.split_estimate_frame(model) == (model, True)
