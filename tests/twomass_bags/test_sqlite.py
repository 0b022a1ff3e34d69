"""sqlite3 bags, compressed or damaged, and repairs that cannot finish."""

from __future__ import annotations

import errno
import os
import time
from pathlib import Path

import pytest

from tests.conftest import run_cli
from twomass_bags.health import inspect
from twomass_bags.repair import repair
from twomass_common.errors import BagError


def _simulate(out: Path, *extra: str) -> Path:
    run_cli("simulate", "--scenario", "step", "--plant", "clean", "--storage", "sqlite3",
            "--out", str(out), *extra, check=True)
    return out


def test_compressed_sqlite_bag_has_info_and_repairs(tmp_path: Path) -> None:
    """A .db3.zstd bag: info reads it, repair --force rebuilds it with every message."""
    bag = _simulate(tmp_path / "sq")
    assert [p.name for p in bag.iterdir() if p.suffix == ".zstd"] == ["sq.db3.zstd"]
    proc = run_cli("bag", "info", str(bag), check=True)
    assert "Messages:     4001" in proc.stdout
    assert not inspect(bag).problems
    rep = repair(bag)
    assert sum(rep.counts.values()) == 4001 and rep.complete


def test_damaged_sqlite_page_costs_its_rows_only(tmp_path: Path) -> None:
    """One 4 KiB page overwritten: info names the rows and what repair recovers; repair does."""
    bag = _simulate(tmp_path / "sq", "--no-compress")
    db = bag / "sq.db3"
    with db.open("r+b") as fh:
        fh.seek(4096 * 20)
        fh.write(b"\xff" * 4096)
    h = inspect(bag)
    assert 3900 < h.total < 4001 and h.damage and h.damage[0].unit == "rows"
    line = run_cli("bag", "info", str(bag)).stderr.strip()
    assert "cannot be read" in line and f"recovers {h.total} of 4001" in line
    proc = run_cli("bag", "repair", str(bag), check=True)
    assert f"{h.total} messages recovered" in proc.stdout and "lost" in proc.stdout
    assert "every message" not in proc.stdout
    assert f"Messages:     {h.total}" in run_cli("bag", "info", str(bag), check=True).stdout


def test_repair_that_cannot_write_is_one_line(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A read-only file system beside the bag: a BagError, the original unchanged."""
    bag = _simulate(tmp_path / "sq", "--no-compress")
    before = (bag / "sq.db3").read_bytes()

    def read_only(self: Path, *_a: object, **_k: object) -> None:
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(Path, "mkdir", read_only)
    with pytest.raises(BagError, match="read-only"):
        repair(bag)
    assert (bag / "sq.db3").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sq"]


def test_stale_work_folder_of_a_killed_repair_is_cleaned(tmp_path: Path) -> None:
    """A .BAG.repairing nobody owns (its repair was killed) does not block the next one."""
    bag = _simulate(tmp_path / "sq")
    work = tmp_path / ".sq.repairing"
    work.mkdir()
    (work / "owner.lock").write_text("12345\n")  # no process holds its lock
    repair(bag, keep_backup=False)
    assert not work.exists()
    work.mkdir()  # a killed repair that had not made its lock yet, a while ago
    old = time.time() - 60
    os.utime(work, (old, old))
    repair(bag, keep_backup=False)
    assert not work.exists()


def test_live_work_folder_blocks(tmp_path: Path) -> None:
    """A .BAG.repairing whose owner still runs is in the way."""
    import fcntl

    bag = _simulate(tmp_path / "sq")
    work = tmp_path / ".sq.repairing"
    work.mkdir()
    fd = os.open(work / "owner.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        with pytest.raises(BagError, match="in the way"):
            repair(bag)
    finally:
        os.close(fd)
