"""Atomic file writes: write a temporary sibling, then `os.replace` it over the target.

A reader never sees a half-written file, and a write that fails leaves the old file intact and
removes its temporary file. Parent folders are created as needed. Only a regular file (or
nothing) is ever replaced: a symbolic link, FIFO, device, socket or folder at the target is
refused with a `UsageError` (`regular_target`), checked before writing and again just before
the rename, so `--json /dev/null` or `--png link-to-elsewhere` never replaces the special
file or writes through the link.
"""

from __future__ import annotations

import os
import stat
import uuid
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, Any

from mrcap_env.errors import UsageError

_KINDS = (
    (stat.S_ISLNK, "a symbolic link"),
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def regular_target(path: str | os.PathLike) -> Path:
    """`path` as a `Path` if it names a regular file or nothing yet.

    Raises:
        UsageError: Something other than a regular file is there (the link itself is looked
            at, not what it points to).
    """
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return path
    for test, kind in _KINDS:
        if test(mode):
            raise UsageError(
                f"{path}: is {kind}; outputs are written to regular files only "
                "(remove it or choose another name)"
            )
    if not stat.S_ISREG(mode):
        raise UsageError(f"{path}: not a regular file; outputs are written to regular files only")
    return path


def _temp_sibling(path: Path, suffix: str) -> Path:
    """A fresh hidden name next to `path`, ending in `suffix` so libraries detect the format."""
    return path.with_name(f".{path.stem}.{uuid.uuid4().hex[:12]}.tmp{suffix}")


def _fsync(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


@contextmanager
def atomic_write(
    path: str | os.PathLike, mode: str = "wb", *, encoding: str | None = None
) -> Iterator[IO[Any]]:
    """Open a temporary file to write `path` through; it replaces `path` only on success.

    Args:
        path: Target file.
        mode: A write mode: `wb` (default), `w` or `wt`.
        encoding: Text encoding in text mode (default UTF-8).

    Yields:
        The open temporary file.
    """
    if mode not in ("wb", "w", "wt"):
        raise ValueError(f"atomic_write mode={mode!r}: must be 'wb', 'w' or 'wt'")
    path = regular_target(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = _temp_sibling(path, path.suffix)
    binary = "b" in mode
    kwargs = {} if binary else {"encoding": encoding or "utf-8"}
    try:
        # "x": exclusive creation, with the usual umask permissions (unlike mkstemp's 0600).
        with open(temp, mode.replace("w", "x"), **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        regular_target(path)
        os.replace(temp, path)
    except BaseException:
        with suppress(FileNotFoundError):
            temp.unlink()
        raise


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path for a library that writes by file name; renamed to `path` on exit.

    Args:
        path: Target file.
        suffix: Ending of the temporary name (default: that of `path`), for format detection.

    Yields:
        A path in the same folder that does not exist yet; the caller must create it.
    """
    path = regular_target(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = _temp_sibling(path, path.suffix if suffix is None else suffix)
    try:
        yield temp
        if not temp.exists():
            raise FileNotFoundError(f"nothing was written to {temp} (the temporary for {path})")
        _fsync(temp)
        regular_target(path)
        os.replace(temp, path)
    except BaseException:
        with suppress(FileNotFoundError):
            temp.unlink()
        raise
