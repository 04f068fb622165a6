"""Input files checked before they are read: regular files only, of a bounded size.

A path a user names may be a FIFO (an `open` that blocks for ever), a device (`/dev/zero`,
read until memory runs out), a folder or a file far larger than any real input. Every reader
of an input file goes through `read_input` (the bytes, into memory) or `check_input` (a path
handed on to a reader that takes paths, such as `np.load` or `zipfile`): the path is
`stat`ed first and refused unless it is a regular file (a link to one is fine) no larger
than the limit of its kind; the file is then opened without blocking and checked again on the
open descriptor, and at most `limit` bytes are read, so a file swapped or grown between the
two checks is refused too. `check_zip` bounds the inflated size of a zip archive's members
(an `.npz`, SB3's `model.zip`) before any member is read.

| limit | bytes | files |
|---|---|---|
| `MAX_SCENARIO_BYTES` | 1 MiB | scenario files (`--scenario`, `mrcap scenario validate`, `simulate FILE`) |
| `MAX_SPACE_BYTES` | 1 MiB | sweep space files |
| `MAX_RUN_JSON_BYTES` | 64 MiB | a run folder's JSON files (`config.json`, `result.json`, manifests, `policy.json`, ...) |
| `MAX_RUN_FILE_BYTES` | 1 GiB | any other file of a run folder read into memory (weights, optimizer state) |
| `MAX_INFLATED_BYTES` | 1 GiB | the members of `model.zip` on `--resume`, together |
"""  # noqa: E501

from __future__ import annotations

import os
import stat
import zipfile
from pathlib import Path

from mrcap_env.errors import UsageError

MiB = 1 << 20
MAX_SCENARIO_BYTES = 1 * MiB
"""Largest scenario file [bytes]: the YAML reader takes about 12 s and 170 MiB per MiB here,
and a scenario within the list limits (`MAX_OBSTACLES` rows of obstacles, `MAX_EVENTS`
events) is a few hundred KiB."""
MAX_SPACE_BYTES = 1 * MiB
"""Largest sweep space file [bytes], for the same reason."""
MAX_RUN_JSON_BYTES = 64 * MiB
"""Largest JSON file of a run folder [bytes]: a manifest of thousands of checkpoints is a few
MiB; `json.loads` holds about ten times the text in memory."""
MAX_RUN_FILE_BYTES = 1024 * MiB
"""Largest other file of a run folder read into memory [bytes] (weights, optimizer state): a
network of 130 million float64 parameters, a hundred times the largest `mrcap train` writes."""
MAX_INFLATED_BYTES = 1024 * MiB
"""Largest total inflated size of a zip archive's members [bytes] (SB3's `model.zip`): what is
read back into memory on `--resume`; an archive a few KiB long can inflate to gigabytes."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):  # fmt: skip
        if test(mode):
            return name
    return "not a regular file"


def _check_stat(path: Path, info: os.stat_result, what: str, limit: int) -> None:
    if not stat.S_ISREG(info.st_mode):
        raise UsageError(f"{path}: the {what} is {_kind(info.st_mode)}; give a regular file")
    if info.st_size > limit:
        raise UsageError(f"{path}: the {what} is {info.st_size:,} bytes, above the "
                         f"{limit:,} bytes a {what} may have")  # fmt: skip


def _reason(error: OSError) -> str:
    return error.strerror or type(error).__name__


def check_input(path: str | os.PathLike[str], what: str, limit: int) -> Path:
    """`path`, once `stat` says it is a regular file of at most `limit` bytes.

    Args:
        path: The file (a symbolic link is followed).
        what: What the file is, for the message (``"scenario file"``).
        limit: Its largest size [bytes].

    Raises:
        UsageError: Missing, unreadable, not a regular file or too large, naming the file.
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except (OSError, ValueError) as error:
        reason = _reason(error) if isinstance(error, OSError) else str(error)
        raise UsageError(f"{path}: cannot read the {what} ({reason})") from None
    _check_stat(path, info, what, limit)
    return path


def read_input(path: str | os.PathLike[str], what: str, limit: int) -> bytes:
    """The bytes of the regular file `path` of at most `limit` bytes (see `check_input`).

    The file is opened without blocking (a FIFO put there after the check does not hang) and
    checked again on the open descriptor; at most `limit` bytes are read.

    Raises:
        UsageError: As `check_input`, or the file grew beyond `limit` while it was read.
    """
    path = check_input(path, what, limit)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as error:
        raise UsageError(f"{path}: cannot read the {what} ({_reason(error)})") from None
    with os.fdopen(fd, "rb") as f:
        _check_stat(path, os.fstat(f.fileno()), what, limit)
        data = f.read(limit + 1)
    if len(data) > limit:
        raise UsageError(f"{path}: the {what} grew beyond {limit:,} bytes while it was read")
    return data


def read_input_text(path: str | os.PathLike[str], what: str, limit: int) -> str:
    """`read_input` decoded as UTF-8, a `UsageError` naming the file if it is not text."""
    data = read_input(path, what, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise UsageError(f"{path}: the {what} is not UTF-8 text (byte {error.start})") from None


def memory_bytes() -> int:
    """The machine's physical memory [bytes] (8 GiB where the system does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return 8 << 30


def check_zip(path: str | os.PathLike[str], what: str, limit: int = MAX_INFLATED_BYTES) -> Path:
    """`path`, once it is a regular file holding a zip archive whose members inflate to at
    most `limit` bytes together (the sizes its directory declares, which `zipfile` enforces
    as it reads).

    Raises:
        UsageError: Not a regular file, not a zip archive (truncated?), or inflating beyond
            `limit`, naming the file.
    """
    path = check_input(path, what, limit)
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as error:
        raise UsageError(f"{path}: the {what} is not a readable zip archive (truncated or "
                         f"damaged?): {error}") from None  # fmt: skip
    total = sum(member.file_size for member in members)
    if total > limit:
        raise UsageError(f"{path}: the {what}'s members inflate to {total:,} bytes, above "
                         f"{limit:,} (MAX_INFLATED_BYTES)")  # fmt: skip
    return path


__all__ = [
    "MAX_INFLATED_BYTES",
    "MAX_RUN_FILE_BYTES",
    "MAX_RUN_JSON_BYTES",
    "MAX_SCENARIO_BYTES",
    "MAX_SPACE_BYTES",
    "check_input",
    "check_zip",
    "memory_bytes",
    "read_input",
    "read_input_text",
]
