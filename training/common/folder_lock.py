"""One command at a time writes an output folder: a lock file inside it (`filelock`).

`mrcap sweep` and `mrcap train` hold their `--out` folder's lock for as long as they write it;
a second command on the same folder is refused at once with one line, instead of both
writing it in turn. The lock is the operating system's (released when the process ends,
even killed), so a stale lock file left behind blocks nothing.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from filelock import FileLock, Timeout

from mrcap_env.errors import UsageError


@contextmanager
def folder_lock(folder: str | Path, name: str, command: str) -> Iterator[None]:
    """Hold `folder/name` (creating the folder); refuse at once if another process holds it.

    Args:
        folder: The output folder.
        name: The lock file's name inside it (e.g. ``.sweep.lock``).
        command: What holds it, for the message (e.g. ``mrcap sweep``).

    Raises:
        UsageError: Another process holds the lock.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lock = FileLock(folder / name, timeout=0)
    try:
        lock.acquire()
    except Timeout:
        raise UsageError(f"{folder} is in use by another {command} (it holds {folder / name}); "
                         "wait for it to finish or choose another --out") from None  # fmt: skip
    try:
        yield
    finally:
        lock.release()
