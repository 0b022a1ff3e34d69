"""A client's speed setpoint: what is taken and what is refused."""

from __future__ import annotations

import json

import pytest

from twomass_bags.codec import JointStateCodec
from twomass_nodes.operate.publish import W_REF_MAX, decode_setpoint


def test_json_and_cdr_setpoints() -> None:
    """{"w_ref": x}, a JointState in JSON, and a JointState in CDR give w_ref."""
    assert decode_setpoint("json", b'{"w_ref": 0.3}') == 0.3
    assert decode_setpoint("json", json.dumps({"name": ["w_ref"], "position": [-0.2]})
                           .encode()) == -0.2
    raw = JointStateCodec(("w_ref",)).encode_one(5_000_000, (0.4,))
    assert decode_setpoint("cdr", raw) == 0.4


@pytest.mark.parametrize("data, words", [
    (b"{nope", "not JSON"), (b'{"speed": 1}', "expected"), (b'{"w_ref": "fast"}', "one number"),
    (b'{"w_ref": true}', "one number"), (b'{"position": [0.1, 0.2]}', "one number"),
    (b'{"w_ref": 1e9}', f"+-{W_REF_MAX:g} p.u."), (b'{"w_ref": NaN}', "finite")])
def test_bad_setpoints_are_refused_naming_why(data: bytes, words: str) -> None:
    """Anything but one finite speed within the bound is refused with the reason."""
    with pytest.raises(ValueError, match=words.replace("+", r"\+").replace(".", r"\.")):
        decode_setpoint("json", data)


def test_cdr_garbage_is_refused() -> None:
    """Bytes that are no JointState are refused, not decoded into nonsense."""
    with pytest.raises(ValueError, match="JointState"):
        decode_setpoint("cdr", b"\x00\x01\x00\x00garbage")
