"""SHA-256 manifests of run folders: every file a run wrote, checked before it is read.

A `manifest.json` lists files by their path relative to its folder:

```json
{"format": "mrcap-manifest/1", "files": {"policy.safetensors": {"sha256": "...", "bytes": 9012}}}
```

Each checkpoint folder of a run has one, written last (after every other file of the
checkpoint, before `latest.json` points at it), and a finished run has one at its root,
written after `result.json`. A reader takes a file's bytes through `Manifest.read`, which
refuses, in one line naming the file, a file that is not listed or whose hash differs (a
flipped byte, a truncated copy, a hand edit). The manifest guards against damage, not against
a forger, who can rewrite it too: what makes a hostile run folder harmless is that every file
read for evaluation is data (JSON, safetensors), never code.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mrcap_env.errors import UsageError
from mrcap_env.inputs import MAX_RUN_FILE_BYTES, MAX_RUN_JSON_BYTES, check_input, read_input

MANIFEST = "manifest.json"
FORMAT = "mrcap-manifest/1"
_CHUNK = 1 << 20


def file_digest(path: str | Path) -> tuple[str, int]:
    """(SHA-256 hex digest, size in bytes) of the file at `path`."""
    h, size = hashlib.sha256(), 0
    with open(path, "rb") as f:
        while block := f.read(_CHUNK):
            h.update(block)
            size += len(block)
    return h.hexdigest(), size


def manifest_bytes(folder: str | Path, names: Iterable[str]) -> bytes:
    """The text of a manifest of the files `names` (POSIX paths relative to `folder`)."""
    folder = Path(folder)
    files = {}
    for name in sorted(names):
        digest, size = file_digest(folder / name)
        files[name] = {"sha256": digest, "bytes": size}
    return (json.dumps({"format": FORMAT, "files": files}, indent=1) + "\n").encode()


class Manifest:
    """The manifest of `folder`, to read the folder's files through.

    Args:
        folder: A folder with a `manifest.json`.
        missing: The message's end when the folder has no manifest (what to do instead).

    Raises:
        UsageError: No manifest, or one that is not a manifest of this format.
    """

    def __init__(self, folder: str | Path, missing: str = "") -> None:
        self.folder = Path(folder)
        path = self.folder / MANIFEST
        if not path.exists():
            raise UsageError(f"{self.folder}: no {MANIFEST}{missing}")
        data = read_input(path, "manifest", MAX_RUN_JSON_BYTES)
        try:
            record = json.loads(data)
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise UsageError(f"{path}: not a valid manifest (damaged?)") from None
        files = record.get("files") if isinstance(record, dict) else None
        if (
            not isinstance(files, dict)
            or record.get("format") != FORMAT
            or not all(_entry_ok(v) for v in files.values())
        ):
            raise UsageError(f"{path}: not a manifest of format {FORMAT!r}")
        self.files: dict[str, dict[str, Any]] = files

    def __contains__(self, name: str) -> bool:
        return name in self.files

    def _entry(self, name: str) -> dict[str, Any]:
        if name not in self.files:
            raise UsageError(f"{self.folder / name}: not listed in {self.folder / MANIFEST}")
        return self.files[name]

    def _refuse(self, name: str) -> UsageError:
        return UsageError(
            f"{self.folder / name}: its SHA-256 differs from {MANIFEST}'s (damaged, truncated "
            "or edited since it was written); restore the file or train the run again"
        )

    def _stat(self, name: str, limit: int) -> tuple[Path, dict[str, Any]]:
        """The path and entry of the listed file `name`, once `stat` says it is a regular file
        of at most `limit` bytes and of the size its entry lists."""
        entry = self._entry(name)
        path = self.folder / name
        if not path.exists() and not path.is_symlink():
            raise UsageError(f"{path}: listed in {MANIFEST} but missing")
        check_input(path, "run file", limit)
        if path.stat().st_size != entry["bytes"]:
            raise self._refuse(name)
        return path, entry

    def read(self, name: str) -> bytes:
        """The bytes of the listed file `name`, checked against its hash: a regular file of at
        most `MAX_RUN_JSON_BYTES` (a `.json`) or `MAX_RUN_FILE_BYTES` (any other) bytes."""
        limit = MAX_RUN_JSON_BYTES if name.endswith(".json") else MAX_RUN_FILE_BYTES
        path, entry = self._stat(name, limit)
        data = read_input(path, "run file", entry["bytes"])
        if len(data) != entry["bytes"] or hashlib.sha256(data).hexdigest() != entry["sha256"]:
            raise self._refuse(name)
        return data

    def check(self, name: str, limit: int = MAX_RUN_FILE_BYTES) -> Path:
        """The path of the listed file `name` once its contents match its hash (read in chunks,
        for large files handed on by path); a regular file of at most `limit` bytes."""
        path, entry = self._stat(name, limit)
        if file_digest(path) != (entry["sha256"], entry["bytes"]):
            raise self._refuse(name)
        return path


def _entry_ok(entry: Any) -> bool:
    return (
        isinstance(entry, dict)
        and isinstance(entry.get("sha256"), str)
        and isinstance(entry.get("bytes"), int)
    )
