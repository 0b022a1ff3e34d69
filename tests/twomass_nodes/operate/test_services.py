"""The JSON requests of the Foxglove services: checked against their schemas."""

from __future__ import annotations

import pytest

from twomass_common.errors import ConfigError
from twomass_nodes.operate.services import SERVICES, _check

BY_NAME = {v.name: v for v in SERVICES}


def test_the_services_and_their_required_fields() -> None:
    """The five verbs, each request naming what the CLI takes."""
    assert set(BY_NAME) == {"twomass/estimator/list", "twomass/estimator/start",
                            "twomass/estimator/stop", "twomass/estimator/reload",
                            "twomass/use"}
    assert BY_NAME["twomass/estimator/start"].schema["required"] == ["name"]
    assert set(BY_NAME["twomass/estimator/start"].schema["properties"]) == \
        {"name", "model", "params"}
    assert BY_NAME["twomass/estimator/reload"].schema["required"] == ["name", "model"]
    assert not BY_NAME["twomass/estimator/list"].control


def test_good_requests_pass() -> None:
    """A request of the schema comes back as its object (an empty payload is {})."""
    assert _check(BY_NAME["twomass/use"], b'{"name": "kalman"}') == {"name": "kalman"}
    assert _check(BY_NAME["twomass/estimator/list"], b"") == {}
    req = b'{"name": "kalman", "params": {"q_mL": 0.05}}'
    assert _check(BY_NAME["twomass/estimator/start"], req)["params"] == {"q_mL": 0.05}


@pytest.mark.parametrize("service, payload, words", [
    ("twomass/use", b"{not json", "not JSON"),
    ("twomass/use", b"[1, 2]", "expected a JSON object"),
    ("twomass/use", b"{}", "missing field 'name'"),
    ("twomass/use", b'{"name": "kalman", "speed": 2}', "unknown field 'speed'"),
    ("twomass/use", b'{"name": 3}', "name must be a string"),
    ("twomass/estimator/start", b'{"name": "kalman", "params": [1]}', "params must be"),
    ("twomass/estimator/reload", b'{"name": "nn_ff"}', "missing field 'model'"),
    ("twomass/use", b"\xff\xfe", "not JSON")])
def test_bad_requests_are_refused_naming_why(service: str, payload: bytes, words: str) -> None:
    """Each malformed request is one ConfigError that says what was expected."""
    with pytest.raises(ConfigError, match=words):
        _check(BY_NAME[service], payload)
