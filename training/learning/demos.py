"""Demonstrations: the dataset of recorded episodes and its NPZ file, with a documented schema.

A folder of demonstrations holds `demos.npz` (the data, with its metadata inside) and
`metadata.json` (a readable copy of the metadata), each written atomically. They are made by
`training.learning.collection` (`mrcap collect`, which rolls a policy out) and read by the
imitation learners (`mrcap train --demos`).

## Schema (version 1)
T steps in E episodes, D = observation size, A = action size; episode `e` is the rows
`episode_starts[e] : episode_starts[e] + episode_lengths[e]`, in seed order.

| array | shape | dtype | meaning |
|---|---|---|---|
| `observations` | (T, D) | float32 | observation the action was chosen from |
| `actions` | (T, A) | float32 | the policy's normalised action (the env's action mode): the label to imitate |
| `executed_actions` | (T, A) | float32 | action sent to the env: `actions`, plus the exploration noise if any (`metadata["noise"]`), clipped to [-1, 1] |
| `rewards` | (T,) | float32 | reward of the step |
| `terminated` | (T,) | bool | the env terminated after the step (success, or no robot left) |
| `truncated` | (T,) | bool | the time limit truncated after the step |
| `status` | (T,) | int8 | solver status of a plan made at this step, `STATUS_NAMES[code]` (`none`: no plan) |
| `episode_starts` | (E,) | int64 | first row of each episode |
| `episode_lengths` | (E,) | int64 | steps of each episode |
| `episode_seeds` | (E,) | int64 | `env.reset(seed=...)` of each episode |
| `episode_success` | (E,) | bool | `info["is_success"]` at the episode's end |
| `final_observations` | (E, D) | float32 | observation after each episode's last step |
| `metadata` | () | str | JSON: schema version, policy, mode, action mode, scenario name and config, seeds, the observation layout's slices, versions, git commit, command line |
"""  # noqa: E501

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrcap_env.errors import UsageError
from mrcap_env.inputs import check_zip, memory_bytes
from training.common.atomic import atomic_write

SCHEMA_VERSION = 1
STATUS_NAMES = ("none", "ok", "early_exit", "not_converged", "failed")
"""Names of the `status` codes; `none` marks steps at which no plan was made."""
DATA_FILE = "demos.npz"
META_FILE = "metadata.json"
STEP_ARRAYS = (
    "observations",
    "actions",
    "executed_actions",
    "rewards",
    "terminated",
    "truncated",
    "status",
)
EPISODE_ARRAYS = ("episode_seeds", "episode_success", "final_observations")


@dataclass
class Demonstrations:
    """A set of episodes in the schema of this module (arrays as documented above)."""

    observations: np.ndarray
    actions: np.ndarray
    executed_actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    status: np.ndarray
    episode_starts: np.ndarray
    episode_lengths: np.ndarray
    episode_seeds: np.ndarray
    episode_success: np.ndarray
    final_observations: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t, e = len(self.observations), len(self.episode_starts)
        for name in STEP_ARRAYS:
            if len(getattr(self, name)) != t:
                raise ValueError(
                    f"demonstrations: {name} has {len(getattr(self, name))} rows, observations {t}"
                )
        for name in ("episode_lengths", *EPISODE_ARRAYS):
            if len(getattr(self, name)) != e:
                raise ValueError(
                    f"demonstrations: {name} has {len(getattr(self, name))} rows, "
                    f"episode_starts {e}"
                )
        ends = self.episode_starts + self.episode_lengths
        contiguous = np.array_equal(self.episode_starts, np.concatenate([[0], ends[:-1]]))
        if e and not (contiguous and ends[-1] == t):
            raise ValueError("demonstrations: episodes must tile the rows in order")

    @property
    def n_steps(self) -> int:
        return len(self.observations)

    @property
    def n_episodes(self) -> int:
        return len(self.episode_starts)

    def episode(self, e: int) -> slice:
        """Rows of episode `e`."""
        start = int(self.episode_starts[e])
        return slice(start, start + int(self.episode_lengths[e]))

    def arrays(self) -> dict[str, np.ndarray]:
        names = (*STEP_ARRAYS, "episode_starts", "episode_lengths", *EPISODE_ARRAYS)
        return {name: getattr(self, name) for name in names}

    def save(self, folder: str | Path) -> Path:
        """Write `folder/demos.npz` and then `folder/metadata.json`, each atomically."""
        folder = Path(folder)
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **self.arrays(), metadata=np.array(json.dumps(self.metadata)))
        with atomic_write(folder / DATA_FILE) as f:
            f.write(buffer.getvalue())
        with atomic_write(folder / META_FILE, "w") as f:
            json.dump(self.metadata, f, indent=2)
        return folder / DATA_FILE

    @classmethod
    def load(cls, path: str | Path) -> Demonstrations:
        """Read a folder written by `save` (or its `demos.npz`); checks the schema version."""
        path = Path(path)
        if path.is_dir():
            path = path / DATA_FILE
        check_zip(path, "demonstrations file", memory_bytes() // 2)
        try:
            with np.load(path, allow_pickle=False) as data:
                metadata = json.loads(str(data["metadata"]))
                version = metadata.get("schema_version")
                if version != SCHEMA_VERSION:
                    raise UsageError(
                        f"{path}: schema_version {version!r}, expected {SCHEMA_VERSION}"
                    )
                names = (*STEP_ARRAYS, "episode_starts", "episode_lengths", *EPISODE_ARRAYS)
                return cls(**{name: data[name] for name in names}, metadata=metadata)
        except (OSError, UsageError):
            raise
        except (ValueError, KeyError, EOFError, zipfile.BadZipFile, AttributeError) as error:
            raise UsageError(f"{path}: not a demonstrations file of `mrcap collect` "
                             f"(corrupted or truncated?): {error}") from None  # fmt: skip

    @classmethod
    def concatenate(
        cls, parts: Sequence[Demonstrations], metadata: dict | None = None
    ) -> Demonstrations:
        """One dataset with the episodes of `parts`, in order."""
        if not parts:
            raise ValueError("concatenate needs at least one dataset")
        lengths = np.concatenate([p.episode_lengths for p in parts])
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        joined = {
            name: np.concatenate([getattr(p, name) for p in parts])
            for name in (*STEP_ARRAYS, *EPISODE_ARRAYS)
        }
        return cls(
            **joined,
            episode_starts=starts,
            episode_lengths=lengths.astype(np.int64),
            metadata=dict(parts[0].metadata if metadata is None else metadata),
        )

    @classmethod
    def from_rows(
        cls, rows: dict[str, list], seed: int, success: bool, final_observation: np.ndarray
    ) -> Demonstrations:
        """One recorded episode from its per-step rows (`STEP_ARRAYS`) and last observation."""
        return cls(
            observations=np.asarray(rows["observations"], dtype=np.float32),
            actions=np.asarray(rows["actions"], dtype=np.float32),
            executed_actions=np.asarray(rows["executed_actions"], dtype=np.float32),
            rewards=np.asarray(rows["rewards"], dtype=np.float32),
            terminated=np.asarray(rows["terminated"], dtype=bool),
            truncated=np.asarray(rows["truncated"], dtype=bool),
            status=np.asarray(rows["status"], dtype=np.int8),
            episode_starts=np.zeros(1, dtype=np.int64),
            episode_lengths=np.array([len(rows["rewards"])], dtype=np.int64),
            episode_seeds=np.array([seed], dtype=np.int64),
            episode_success=np.array([bool(success)]),
            final_observations=np.array(final_observation, dtype=np.float32)[None],
        )

    def episodes(self) -> list[Demonstrations]:
        """The episodes of the dataset, one dataset each (without metadata)."""
        out = []
        for e in range(self.n_episodes):
            rows = self.episode(e)
            steps = {name: getattr(self, name)[rows] for name in STEP_ARRAYS}
            each = {name: getattr(self, name)[e : e + 1] for name in EPISODE_ARRAYS}
            out.append(Demonstrations(**steps, **each, episode_starts=np.zeros(1, np.int64),
                                      episode_lengths=self.episode_lengths[e : e + 1]))  # fmt: skip
        return out


_MOVED = {
    **dict.fromkeys(("Noise", "CollectSpec", "collect", "record_episode", "record_batch",
                     "with_metadata"), "collection"),
    **dict.fromkeys(("collect_to_folder", "EPISODES", "SPEC_FILE"), "collection_folder"),
}  # fmt: skip
"""Names that moved to `training.learning.collection` and `.collection_folder`, still
importable from here."""


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module(f"training.learning.{_MOVED[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
