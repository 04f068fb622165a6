"""A collection in a folder (`mrcap collect --out`): each finished episode kept at once, and
`--resume` to continue an interrupted collection or to add seeds to a finished one.

```
demos/NAME/
  demos.npz, metadata.json   the finished dataset (`training.learning.demos`)
  episodes/<seed>.npz        while collecting: each finished episode
  episodes/spec.json         while collecting: what is rolled out
```

`--resume` reconciles what the folder holds with what is asked:

* the collection must be of the same spec (scenario, overrides, policy, mode, action mode,
  noise, batch); a mismatch is refused in one line naming the field;
* the result holds every episode the folder already had (in its dataset or its episode files)
  and the seeds asked for, in seed order: `--seed 1003 --episodes 1` on a finished 1000-1002
  gives 1000-1003, as `--seed 1000 --episodes 4` does;
* with `batch` > 1 a team's numbers depend (at the rounding level) on its place in the batch,
  so every batch of the seeds asked for that is not complete is rolled out again whole: a
  collection grown to the seeds S then equals an uninterrupted collection of S, while added
  seeds outside it run in batches of their own.
"""

from __future__ import annotations

import io
import json
import shutil
import time
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from mrcap_env.errors import UsageError
from mrcap_env.inputs import check_input, check_zip, memory_bytes
from training.common.atomic import atomic_write
from training.common.backend import Backend
from training.learning.collection import CollectSpec, collect, with_metadata
from training.learning.demos import DATA_FILE, Demonstrations

EPISODES = "episodes"
"""Subfolder of a collection in progress: one ``<seed>.npz`` per finished episode."""
SPEC_FILE = "spec.json"
"""What the collection in progress rolls out (checked on resume)."""
OPTIONS = {"scenario": "--scenario", "overrides": "--set", "policy": "--policy",
           "mode": "--mode", "action_mode": "--action-mode",
           "noise": "--noise-std/--noise-correlation", "batch": "--batch"}  # fmt: skip
"""The spec's fields that a resumed collection must share, with their `mrcap collect` options."""


def spec_record(spec: CollectSpec) -> dict[str, Any]:
    """The fields of `spec` a resumed collection must share (`OPTIONS`), as JSON data."""
    return _json({
        "scenario": spec.scenario, "policy": spec.policy, "action_mode": spec.action_mode,
        "mode": spec.mode, "overrides": dict(spec.overrides),
        "noise": {"std": list(spec.noise.std), "correlation": list(spec.noise.correlation)},
        "batch": spec.batch,
    })  # fmt: skip


def _json(value: Any) -> Any:
    return json.loads(json.dumps(value))


def _check_spec(source: Path, saved: dict[str, Any], record: dict[str, Any]) -> None:
    """Refuse a resume whose spec differs from the `saved` one (read from `source`) in a
    field; a field the saved record lacks (an older folder's `batch`) is not compared."""
    for key, wanted in record.items():
        if key not in saved or (key == "batch" and saved[key] is None):
            continue
        if _json(saved[key]) != wanted:
            raise UsageError(
                f"--resume: {source} holds a collection with {key} {_json(saved[key])!r}, not "
                f"{wanted!r}; give the same {OPTIONS[key]} or choose another --out"
            )


def _finished(folder: Path, record: dict[str, Any]) -> dict[int, Demonstrations]:
    """The episodes of the folder's finished dataset, by seed, once its spec matches."""
    previous = Demonstrations.load(folder)
    path = folder / DATA_FILE
    _check_spec(path, {k: previous.metadata.get(k) for k in record}, record)
    seeds = [int(s) for s in previous.episode_seeds]
    listed = previous.metadata.get("seeds")
    if len(set(seeds)) != len(seeds) or (listed is not None and listed != seeds):
        raise UsageError(f"--resume: {path} lists its seeds twice or out of step with its "
                         "episodes (damaged or hand-made?); choose another --out")  # fmt: skip
    return {int(p.episode_seeds[0]): p for p in previous.episodes()}


def _episode_file(folder: Path, seed: int) -> Path:
    return folder / EPISODES / f"{seed}.npz"


def _save_episode(folder: Path, part: Demonstrations) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **part.arrays())
    with atomic_write(_episode_file(folder, int(part.episode_seeds[0]))) as f:
        f.write(buffer.getvalue())


def _load_episode(path: Path) -> Demonstrations | None:
    """A saved episode, or None if the file is damaged or inflates beyond half the machine's
    memory (it is then collected again); anything but a regular file is refused."""
    limit = memory_bytes() // 2
    check_input(path, "collected episode", limit)
    try:
        check_zip(path, "collected episode", limit)
        with np.load(path, allow_pickle=False) as data:
            return Demonstrations(**{name: data[name] for name in data.files})
    except (OSError, ValueError, KeyError, EOFError, TypeError, zipfile.BadZipFile):
        return None  # a UsageError of check_zip is a ValueError


def collect_to_folder(
    spec: CollectSpec,
    seeds: Iterable[int],
    folder: str | Path,
    *,
    resume: bool = False,
    workers: int | None = 1,
    progress: bool = True,
    backend: Backend = "local",
    address: str | None = None,
) -> Demonstrations:
    """`collect` into `folder`, each finished episode kept at once (module docstring).

    Episodes are written to ``folder/episodes/<seed>.npz`` as they finish (atomically); the
    dataset (`Demonstrations.save`) is written once every seed is in, then the episode files
    are removed. With ``resume``, every episode already in the folder is kept and only the
    missing seeds are rolled out (whole batches of `spec.batch` seeds).

    Raises:
        UsageError: The folder holds a collection and ``resume`` is not given, or it holds
            one of another spec (the message names the field).
    """
    folder = Path(folder)
    seeds = [int(s) for s in seeds]
    record = spec_record(spec)
    spec_path = folder / EPISODES / SPEC_FILE
    if (spec_path.exists() or (folder / DATA_FILE).exists()) and not resume:
        raise UsageError(f"{folder} already holds demonstrations; pass --resume to continue "
                         "or extend that collection, or choose another --out")  # fmt: skip
    done = _finished(folder, record) if (folder / DATA_FILE).exists() else {}
    if spec_path.exists():
        try:
            saved = json.loads(spec_path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, ValueError):
            raise UsageError(f"--resume: {spec_path} is not valid JSON (damaged?)") from None
        if not isinstance(saved, dict):
            raise UsageError(f"--resume: {spec_path} is not a collection spec")
        _check_spec(spec_path, saved, record)
        for path in sorted((folder / EPISODES).glob("*.npz")):
            part = _load_episode(path)
            if part is not None:
                done[int(part.episode_seeds[0])] = part
    with atomic_write(spec_path, "w") as f:
        json.dump(record, f)
    size = max(spec.batch, 1)
    batches = [seeds[i : i + size] for i in range(0, len(seeds), size)]
    todo = [s for batch in batches if not all(s in done for s in batch) for s in batch]
    clock = time.perf_counter()
    if todo:
        new = collect(spec, todo, workers=workers, progress=progress, backend=backend,
                      address=address,
                      on_episode=lambda part: _save_episode(folder, part))  # fmt: skip
        done.update({int(p.episode_seeds[0]): p for p in new.episodes()})
    parts = [done[s] for s in sorted(done.keys() | set(seeds))]
    demos = with_metadata(spec, parts, time.perf_counter() - clock)
    demos.save(folder)
    shutil.rmtree(folder / EPISODES, ignore_errors=True)
    return demos
