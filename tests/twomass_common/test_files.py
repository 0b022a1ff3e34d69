"""Input files and output files by the rules of twomass_common.files (docs/files.md)."""

from __future__ import annotations

import errno
import hashlib
import os
from pathlib import Path

import pytest

from twomass_common.errors import ConfigError
from twomass_common.files import (
    MAX_INPUT_BYTES,
    OutputFiles,
    check_output,
    read_input,
    refuse_existing,
    write_text,
)


def _md5(p: Path) -> str:
    return hashlib.md5(p.read_bytes()).hexdigest()


def test_read_input_takes_a_regular_utf8_file(tmp_path: Path) -> None:
    """A small UTF-8 file is read whole."""
    f = tmp_path / "a.yaml"
    f.write_text("name: café\n", encoding="utf-8")
    assert read_input(f, "scenario file") == "name: café\n"


def test_read_input_refuses_a_fifo_without_blocking(tmp_path: Path) -> None:
    """A FIFO with no writer is refused at once, not waited on."""
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        read_input(fifo, "scenario file")


def test_read_input_refuses_devices_folders_and_big_files(tmp_path: Path) -> None:
    """/dev/zero, a folder and a file over the limit are one line each."""
    with pytest.raises(ConfigError, match="not a regular file"):
        read_input("/dev/zero", "model file")
    with pytest.raises(ConfigError, match="is a folder"):
        read_input(tmp_path, "scenario file")
    big = tmp_path / "big.yaml"
    with big.open("wb") as fh:
        fh.truncate(MAX_INPUT_BYTES + 1)  # sparse: no disk used
    with pytest.raises(ConfigError, match="expected at most 16 MiB"):
        read_input(big, "scenario file")
    with pytest.raises(ConfigError, match="does not exist"):
        read_input(tmp_path / "none.yaml", "scenario file")


def test_check_output_rules(tmp_path: Path) -> None:
    """New names pass; links, devices, FIFOs and folders never; a file only with force."""
    assert check_output(tmp_path / "new.json", "model file") == tmp_path / "new.json"
    old = tmp_path / "old.json"
    old.write_text("{}")
    with pytest.raises(ConfigError, match=r"already exists.*--force"):
        check_output(old, "model file")
    assert check_output(old, "model file", force=True) == old
    link = tmp_path / "link.json"
    link.symlink_to(old)
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "nowhere.json")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for p in (link, dangling):
        for force in (False, True):
            with pytest.raises(ConfigError, match="symbolic link"):
                check_output(p, "model file", force=force)
    for force in (False, True):
        with pytest.raises(ConfigError, match="not a regular file"):
            check_output(fifo, "CSV", force=force)
        with pytest.raises(ConfigError, match="not a regular file"):
            check_output("/dev/null", "CSV", force=force)  # only looked at, never opened
        with pytest.raises(ConfigError, match="is a folder"):
            check_output(tmp_path, "CSV", force=force)
    with pytest.raises(ConfigError, match="''"):
        check_output("", "CSV")
    with pytest.raises(ConfigError, match="does not exist"):
        check_output(tmp_path / "no" / "x.csv", "CSV")


def test_refuse_existing_sees_dangling_links(tmp_path: Path) -> None:
    """A bag folder name that is a dangling link is refused, not followed."""
    link = tmp_path / "bag"
    link.symlink_to(tmp_path / "elsewhere")
    with pytest.raises(ConfigError, match="symbolic link"):
        refuse_existing(link, "output bag")
    assert not (tmp_path / "elsewhere").exists()


def test_full_disk_leaves_the_old_file_and_no_temporary(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """ENOSPC while writing: the old file keeps its bytes, no partial file is left."""
    old = tmp_path / "model.json"
    old.write_text('{"old": true}\n')
    before = _md5(old)

    def no_space(*_a: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_space)
    with pytest.raises(ConfigError, match="the disk is full"):
        write_text(old, "x" * 10_000, "model file", force=True)
    assert _md5(old) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.json"]


def test_output_files_are_placed_together_or_not_at_all(tmp_path: Path) -> None:
    """An error before the end of the block places none of the files."""
    with pytest.raises(RuntimeError), OutputFiles("output file") as out:
        out.write_text(tmp_path / "metrics.json", "{}\n")
        raise RuntimeError("the second file failed")
    assert list(tmp_path.iterdir()) == []
    with OutputFiles("output file") as out:
        out.write_text(tmp_path / "metrics.json", "{}\n")
        out.write_bytes(tmp_path / "a.png", b"png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "metrics.json"]
    assert oct((tmp_path / "a.png").stat().st_mode & 0o777) != "0o600"  # not mkstemp's


def test_the_second_of_two_writers_loses(tmp_path: Path) -> None:
    """Two writers of one new name: the file made in between is never replaced."""
    dest = tmp_path / "out.csv"
    out = OutputFiles("CSV")
    out.write_text(dest, "mine\n")
    dest.write_text("theirs\n")  # another command got there first
    with pytest.raises(ConfigError, match="already exists"):
        out.commit()
    assert dest.read_text() == "theirs\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]
