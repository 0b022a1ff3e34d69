"""twomass_testing.plugin: DDS domains of a test's own, also across pytest-xdist workers."""

from __future__ import annotations

import itertools

import pytest

from twomass_testing.plugin import _domains


def _taken(monkeypatch: pytest.MonkeyPatch, worker: str | None, count: int, n: int
           ) -> list[int]:
    """The first ``n`` domains of worker ``worker`` of ``count`` (None: no xdist)."""
    if worker is None:
        monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    else:
        monkeypatch.setenv("PYTEST_XDIST_WORKER", worker)
        monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", str(count))
    return list(itertools.islice(_domains(), n))


@pytest.mark.parametrize("count", [2, 3, 7])
def test_workers_never_share_a_domain(monkeypatch: pytest.MonkeyPatch, count: int) -> None:
    """Each worker's domains, wrapped round many times, are valid and none of another's."""
    seen: dict[int, str] = {}
    for i in range(count):
        for d in _taken(monkeypatch, f"gw{i}", count, 1000):
            assert 1 <= d <= 230
            assert seen.setdefault(d, f"gw{i}") == f"gw{i}", f"domain {d} on two workers"


def test_one_process_cycles_through_every_domain(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without xdist, consecutive tests get distinct domains until all 230 are used."""
    got = _taken(monkeypatch, None, 1, 230)
    assert sorted(got) == list(range(1, 231))
