"""Reading the files a user names, and writing outputs without losing anything (docs/files.md).

Inputs (scenario, parameter, graph and model files) must be regular files of at most
``MAX_INPUT_BYTES``: a FIFO would block for ever, ``/dev/zero`` would fill the memory.

Outputs follow three rules:

- an output that exists is refused unless the command was given ``--force``;
- a symbolic link is never written through, and nothing but a regular file is ever
  replaced (not a device, a FIFO or a folder), with ``--force`` or without;
- every file is written under a temporary name in its own folder, synced, and renamed
  into place only when complete (``OutputFiles``): a full disk or an error leaves what
  was there before and no partial file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from twomass_common.errors import ConfigError, TwomassError

__all__ = ["MAX_INPUT_BYTES", "OutputFiles", "check_output", "os_reason", "read_input",
           "refuse_existing", "write_text", "write_with"]

MAX_INPUT_BYTES = 16 * 1024 * 1024  # 16 MiB: a model file is some kB, a scenario less


def os_reason(exc: OSError) -> str:
    """Why a file operation failed, in the words a user needs."""
    if exc.errno == errno.ENOSPC or exc.errno == errno.EDQUOT:
        return "the disk is full"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "no permission to write there"
    if exc.errno == errno.EROFS:
        return "the file system is read-only"
    return exc.strerror or str(exc)


def read_input(path: str | Path, what: str, *, error: type[TwomassError] = ConfigError,
               missing_hint: str = "") -> str:
    """The UTF-8 text of the regular file ``path`` (at most ``MAX_INPUT_BYTES``)."""
    name = str(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; no effect on a file.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise error(f"{what} '{name}' does not exist{missing_hint}") from None
    except OSError as exc:
        raise error(f"{what} '{name}': cannot read ({exc.strerror})") from None
    st = os.fstat(fd)
    limit = f"expected at most {MAX_INPUT_BYTES // 2**20} MiB"
    why = ("is a folder (expected a file)" if stat.S_ISDIR(st.st_mode) else
           "is not a regular file (a device, FIFO or socket); expected a file"
           if not stat.S_ISREG(st.st_mode) else
           f"is {st.st_size / 2**20:.1f} MiB ({limit})" if st.st_size > MAX_INPUT_BYTES
           else "")
    if why:
        os.close(fd)
        raise error(f"{what} '{name}' {why}")
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read(MAX_INPUT_BYTES + 1)
        except OSError as exc:
            raise error(f"{what} '{name}': cannot read ({exc.strerror})") from None
    if len(data) > MAX_INPUT_BYTES:
        raise error(f"{what} '{name}' grew past {MAX_INPUT_BYTES // 2**20} MiB ({limit})")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} '{name}': not UTF-8 text (byte {exc.start})") from None


def refuse_existing(path: str | Path, what: str, *, error: type[TwomassError] = ConfigError,
                    hint: str = "choose another name or delete it") -> None:
    """Refuse ``path`` if anything has that name, a dangling symbolic link included."""
    p = str(path)
    if os.path.islink(p):
        raise error(f"{what} '{p}' is a symbolic link (outputs are never written through "
                    "a link; expected a new name)")
    if os.path.lexists(p):
        raise error(f"{what} '{p}' already exists (expected a new one: {hint})")


def check_output(path: str | Path, what: str, *, force: bool = False,
                 error: type[TwomassError] = ConfigError) -> Path:
    """Refuse an output file the rules forbid (see the module); returns it as a Path."""
    text = str(path)
    if not text:
        raise error(f"{what} '': expected a file name")
    p = Path(text)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        parent = p.parent
        if not parent.is_dir():
            raise error(f"{what} '{text}': folder '{parent}' does not exist") from None
        return p
    except OSError as exc:
        raise error(f"{what} '{text}': {exc.strerror}") from None
    if stat.S_ISLNK(st.st_mode):
        raise error(f"{what} '{text}' is a symbolic link (outputs are never written through "
                    "a link; expected a file name)")
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} '{text}' is a folder (expected a file name)")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} '{text}' is not a regular file (a device, FIFO or socket); "
                    "it is never replaced")
    if not force:
        raise error(f"{what} '{text}' already exists (expected a new file: choose another "
                    "name, or --force to replace it)")
    return p


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class OutputFiles:
    """Output files written under temporary names and renamed into place together.

    ``with OutputFiles("model file", force=...) as out: out.write_text(path, text)``:
    each path is checked before anything is written; on leaving the block without an
    error every file is renamed into place, on an error every temporary file goes.
    """

    def __init__(self, what: str, *, force: bool = False,
                 error: type[TwomassError] = ConfigError) -> None:
        """Outputs described as ``what`` in messages; ``force``: replace existing files."""
        self.what, self.force, self.error = what, force, error
        self._staged: list[tuple[Path, Path, str]] = []  # (temporary, final, as given)

    def check(self, path: str | Path) -> Path:
        """Check ``path`` now (before any work is done); returns it as a Path."""
        return check_output(path, self.what, force=self.force, error=self.error)

    @contextlib.contextmanager
    def open(self, path: str | Path, *, binary: bool = False,
             newline: str | None = None) -> Iterator[IO[Any]]:
        """A file object writing the temporary file of ``path``."""
        dest = self.check(path)
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp",
                                       dir=dest.parent)
        except OSError as exc:
            self.discard()
            raise self._failed(str(path), exc) from None
        self._staged.append((Path(tmp), dest, str(path)))
        try:
            if binary:
                fh: IO[Any] = os.fdopen(fd, "wb")
            else:
                fh = os.fdopen(fd, "w", encoding="utf-8", newline=newline)
            with fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            self.discard()
            raise self._failed(str(path), exc) from None

    def write_text(self, path: str | Path, text: str) -> None:
        """Stage ``text`` as the content of ``path``."""
        with self.open(path) as fh:
            fh.write(text)

    def write_bytes(self, path: str | Path, data: bytes) -> None:
        """Stage ``data`` as the content of ``path``."""
        with self.open(path, binary=True) as fh:
            fh.write(data)

    def _failed(self, shown: str, exc: OSError) -> TwomassError:
        return self.error(f"cannot write {self.what} '{shown}' ({os_reason(exc)}); nothing "
                          "was written or replaced")

    def _place(self, tmp: Path, dest: Path, shown: str) -> None:
        try:
            st = os.lstat(dest)
        except FileNotFoundError:
            st = None
        mode = (stat.S_IMODE(st.st_mode) if st is not None and stat.S_ISREG(st.st_mode)
                else 0o666 & ~_umask())
        os.chmod(tmp, mode)
        if not self.force:
            try:
                # A hard link never replaces: of two commands writing one name, one wins.
                os.link(tmp, dest)
            except FileExistsError:
                check_output(shown, self.what, force=False, error=self.error)
                raise
            except OSError as exc:
                if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP,
                                     errno.EMLINK):
                    raise
                check_output(shown, self.what, force=False, error=self.error)
                os.rename(tmp, dest)
            else:
                os.unlink(tmp)
            return
        check_output(shown, self.what, force=True, error=self.error)  # as it is now
        os.replace(tmp, dest)

    def commit(self) -> list[Path]:
        """Rename every staged file into place; returns their paths."""
        placed: list[Path] = []
        try:
            while self._staged:
                tmp, dest, shown = self._staged[0]
                self._place(tmp, dest, shown)
                self._staged.pop(0)
                placed.append(dest)
        except OSError as exc:
            self.discard()
            raise self._failed(shown, exc) from None
        finally:
            self.discard()
        return placed

    def discard(self) -> None:
        """Remove every temporary file not yet in place."""
        for tmp, _, _ in self._staged:
            with contextlib.suppress(OSError):
                tmp.unlink()
        self._staged.clear()

    def __enter__(self) -> OutputFiles:
        return self

    def __exit__(self, kind: object, *rest: object) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


def write_text(path: str | Path, text: str, what: str, *, force: bool = False,
               error: type[TwomassError] = ConfigError) -> Path:
    """Write one text file by the output rules (see the module); returns its path."""
    with OutputFiles(what, force=force, error=error) as out:
        out.write_text(path, text)
    return Path(path)


def write_with(path: str | Path, write: Callable[[IO[bytes]], object], what: str, *,
               force: bool = False, error: type[TwomassError] = ConfigError) -> Path:
    """Write one binary file by the output rules: ``write(fh)`` fills it (a figure's
    ``savefig(fh, format="png")``); returns its path."""
    with OutputFiles(what, force=force, error=error) as out, out.open(path, binary=True) as fh:
        write(fh)
    return Path(path)
