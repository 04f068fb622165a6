"""Demonstrations as a Minari dataset: `mrcap collect --format minari`, and BC reading one.

`write_minari(demos, dataset_id, scenario, action_mode)` writes the episodes of a
`Demonstrations` as the Minari dataset `dataset_id` (under `MINARI_DATASETS_PATH`, a relative
one from the working directory, Minari's default `~/.minari/datasets` without it; nothing is
uploaded). Its env spec is
`mrcap/Transport-v0` with the scenario as a plain mapping (the scenario-file schema), so
`minari.load_dataset(dataset_id).recover_environment()` rebuilds the env exactly. Per episode:

| Minari field | from |
|---|---|
| `observations` (T + 1, D) | `observations` then `final_observations` |
| `actions` (T, A) | `executed_actions` (what the env was stepped with) |
| `rewards`, `terminations`, `truncations` (T,) | `rewards`, `terminated`, `truncated` |
| `infos["expert_action"]` (T + 1, A) | `actions`, the policy's label at each observation (zeros at the final one) |
| `infos["status"]` (T + 1,) | `status` (`STATUS_NAMES` codes; 0 at the final observation) |
| `infos["is_success"]` (T + 1,) | True only at the final observation of a successful episode |
| `id`, `seed` | the episode's index and reset seed |

`read_minari(dataset_id)` turns such a dataset back into `Demonstrations` (the labels from
`infos["expert_action"]`, or the actions of a dataset without them); `mrcap train --algo bc
--demos minari:DATASET_ID` trains on it (`imitation_runs.bc_demonstrations`).
"""  # noqa: E501

from __future__ import annotations

import contextlib
import json
import os
import shutil
import warnings
from collections.abc import Iterator
from typing import Any

import numpy as np

from mrcap_env import ENV_ID
from mrcap_env.errors import UsageError
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.files import scenario_to_dict
from training.learning.demos import Demonstrations

PREFIX = "minari:"
"""`--demos minari:DATASET_ID` names a Minari dataset instead of a demonstrations folder."""


def _minari() -> Any:
    try:
        import minari
    except ImportError:
        raise UsageError(
            "the Minari format needs the ecosystem extra: pip install -e '.[ecosystem]'"
        ) from None
    return minari


@contextlib.contextmanager
def absolute_datasets_path() -> Iterator[None]:
    """Within: `MINARI_DATASETS_PATH`, if relative, made absolute from the working directory.

    Minari 0.5 joins a relative root into its own file paths twice
    (`data/mrcap/x-v0/data/data/mrcap/x-v0/data/main_data.hdf5`) and fails to write.
    """
    root = os.environ.get("MINARI_DATASETS_PATH")
    if root is None or os.path.isabs(root):
        yield
        return
    os.environ["MINARI_DATASETS_PATH"] = os.path.abspath(root)
    try:
        yield
    finally:
        os.environ["MINARI_DATASETS_PATH"] = root


def write_minari(
    demos: Demonstrations,
    dataset_id: str,
    scenario: Scenario,
    action_mode: str,
    *,
    algorithm_name: str | None = None,
) -> Any:
    """Write `demos` as the Minari dataset `dataset_id`; returns the `MinariDataset`.

    Args:
        demos: The episodes, as `training.learning.demos.collect` returns them.
        dataset_id: Minari's `(namespace/)(env_name/)dataset_name(-v[version])`, e.g.
            `mrcap/open/fg-v0`.
        scenario: The scenario the episodes ran on (written into the env spec).
        action_mode: The env's action mode of the episodes.
        algorithm_name: Recorded as Minari's `algorithm_name` (the policy spec).

    Raises:
        UsageError: Minari is not installed, the id is malformed or the dataset exists.
    """
    minari = _minari()
    import gymnasium as gym
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.storage.datasets_root_dir import get_dataset_path

    check_new_dataset(dataset_id)
    env = gym.make(ENV_ID, scenario=scenario_to_dict(scenario), action_mode=action_mode)
    buffers = [_episode_buffer(demos, e, EpisodeBuffer) for e in range(demos.n_episodes)]
    try:
        # Minari asks for an author and a code link.
        with absolute_datasets_path(), warnings.catch_warnings():
            for field in ("author", "code_permalink"):
                warnings.filterwarnings("ignore", message=f"`{field}", category=UserWarning)
            return minari.create_dataset_from_buffers(
                dataset_id=dataset_id,
                buffer=buffers,
                env=env,
                eval_env=env.spec,
                algorithm_name=algorithm_name,
                description=json.dumps({"demonstrations": demos.metadata}, default=str),
            )
    except Exception:
        # No half-written dataset: the collection is in memory and can be written again.
        with absolute_datasets_path():
            shutil.rmtree(get_dataset_path(dataset_id), ignore_errors=True)
        raise
    finally:
        env.close()


def check_new_dataset(dataset_id: str) -> None:
    """Raise `UsageError` unless `dataset_id` is a well-formed id of no local Minari dataset."""
    _minari()
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage.datasets_root_dir import get_dataset_path

    try:
        parse_dataset_id(dataset_id)
    except (TypeError, ValueError):  # Minari raises TypeError for an id without a version
        raise UsageError(
            f"Minari dataset id {dataset_id!r}: malformed; expected "
            "(namespace/)(env_name/)dataset_name-v(version), e.g. mrcap/open/fg-v0"
        ) from None
    with absolute_datasets_path():
        exists = get_dataset_path(dataset_id).exists()
    if exists:
        raise UsageError(
            f"Minari dataset {dataset_id!r} exists; delete it (minari delete "
            f"{dataset_id}) or choose another id"
        )


def _episode_buffer(demos: Demonstrations, e: int, buffer_type: type) -> Any:
    rows = demos.episode(e)
    label = demos.actions[rows]
    status = demos.status[rows]
    success = np.zeros(len(label) + 1, dtype=bool)
    success[-1] = bool(demos.episode_success[e])
    return buffer_type(
        id=e,
        seed=int(demos.episode_seeds[e]),
        observations=np.concatenate([demos.observations[rows], demos.final_observations[e][None]]),
        actions=demos.executed_actions[rows],
        rewards=demos.rewards[rows].astype(np.float64),
        terminations=demos.terminated[rows],
        truncations=demos.truncated[rows],
        infos={
            "expert_action": np.concatenate([label, np.zeros_like(label[:1])]),
            "status": np.concatenate([status, np.zeros(1, dtype=status.dtype)]),
            "is_success": success,
        },
    )


def read_minari(dataset_id: str) -> Demonstrations:
    """The episodes of the Minari dataset `dataset_id` as `Demonstrations`.

    Raises:
        UsageError: Minari is not installed or the dataset is not found locally.
    """
    minari = _minari()
    try:
        with absolute_datasets_path():
            dataset = minari.load_dataset(dataset_id)
    except (FileNotFoundError, ValueError) as error:
        raise UsageError(f"--demos {PREFIX}{dataset_id}: {error}") from None
    parts = []
    episodes = list(dataset.iterate_episodes())
    meta = dataset.storage.get_episode_metadata([episode.id for episode in episodes])
    for episode, info in zip(episodes, meta, strict=True):
        seed = info.get("seed")
        obs = np.asarray(episode.observations, dtype=np.float32)
        executed = np.asarray(episode.actions, dtype=np.float32)
        infos = episode.infos or {}
        label = np.asarray(infos.get("expert_action", np.vstack([executed, executed[:1]])))
        status = np.asarray(infos.get("status", np.zeros(len(obs))))
        success = np.asarray(infos.get("is_success", np.zeros(len(obs), dtype=bool)))
        n = len(executed)
        parts.append(
            Demonstrations(
                observations=obs[:-1],
                actions=label[:-1].astype(np.float32),
                executed_actions=executed,
                rewards=np.asarray(episode.rewards, dtype=np.float32),
                terminated=np.asarray(episode.terminations, dtype=bool),
                truncated=np.asarray(episode.truncations, dtype=bool),
                status=status[:-1].astype(np.int8),
                episode_starts=np.zeros(1, dtype=np.int64),
                episode_lengths=np.array([n], dtype=np.int64),
                episode_seeds=np.array([-1 if seed is None else seed], np.int64),
                episode_success=np.array([bool(success[-1])]),
                final_observations=obs[-1:],
            )
        )
    if not parts:
        raise UsageError(f"--demos {PREFIX}{dataset_id}: the dataset has no episodes")
    return Demonstrations.concatenate(parts, metadata={"minari_dataset": dataset_id})
