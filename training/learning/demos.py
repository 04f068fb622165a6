"""Expert demonstrations: roll out a policy, save an NPZ with a documented schema.

`mrcap collect --policy fg --scenario random --episodes 100 --seed 1000 --out demos/NAME`
writes `demos/NAME/demos.npz` (the data, with its metadata inside) and
`demos/NAME/metadata.json` (a readable copy of the metadata). Both are written atomically,
and only after the last episode: an interrupted collection never leaves a half-written file.
Each finished episode is kept at once in `demos/NAME/episodes/` (`collect_to_folder`), so
`mrcap collect ... --resume` continues an interrupted collection with the seeds still missing.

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
import shutil
import time
import zipfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.errors import UsageError
from policies.batch import BatchPolicy, PerTeam, batch_policy
from policies.catalog import Policy, make_policy
from policies.learned.loaders import ALGOS as LEARNED
from training.common.atomic import atomic_write
from training.common.backend import Backend, run_tasks
from training.common.provenance import provenance, scenario_config
from training.common.scenarios import scenario_from

SCHEMA_VERSION = 1
STATUS_NAMES = ("none", "ok", "early_exit", "not_converged", "failed")
"""Names of the `status` codes; `none` marks steps at which no plan was made."""
DATA_FILE = "demos.npz"
META_FILE = "metadata.json"
_STEP_ARRAYS = (
    "observations",
    "actions",
    "executed_actions",
    "rewards",
    "terminated",
    "truncated",
    "status",
)
_EPISODE_ARRAYS = ("episode_seeds", "episode_success", "final_observations")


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
        for name in _STEP_ARRAYS:
            if len(getattr(self, name)) != t:
                raise ValueError(
                    f"demonstrations: {name} has {len(getattr(self, name))} rows, observations {t}"
                )
        for name in ("episode_lengths", *_EPISODE_ARRAYS):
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
        names = (*_STEP_ARRAYS, "episode_starts", "episode_lengths", *_EPISODE_ARRAYS)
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
        try:
            with np.load(path, allow_pickle=False) as data:
                metadata = json.loads(str(data["metadata"]))
                version = metadata.get("schema_version")
                if version != SCHEMA_VERSION:
                    raise UsageError(
                        f"{path}: schema_version {version!r}, expected {SCHEMA_VERSION}"
                    )
                names = (*_STEP_ARRAYS, "episode_starts", "episode_lengths", *_EPISODE_ARRAYS)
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
            for name in (*_STEP_ARRAYS, *_EPISODE_ARRAYS)
        }
        return cls(
            **joined,
            episode_starts=starts,
            episode_lengths=lengths.astype(np.int64),
            metadata=dict(parts[0].metadata if metadata is None else metadata),
        )


@dataclass(frozen=True)
class Noise:
    """AR(1) exploration noise added to the executed action (DART, Laskey et al. 2017).

    Per episode the std is drawn uniformly from `std` and the correlation from
    `correlation`; n_t = rho n_{t-1} + sqrt(1 - rho^2) sigma e_t with e_t ~ N(0, 1), so every
    n_t has std sigma and a correlation time of about 1 / (1 - rho) steps.
    """

    std: tuple[float, float] = (0.0, 0.0)
    correlation: tuple[float, ...] = (0.0,)

    def __post_init__(self) -> None:
        lo, hi = self.std
        if not 0.0 <= lo <= hi:
            raise ValueError(f"noise std={self.std!r}: needs 0 <= low <= high")
        if not self.correlation or not all(0.0 <= r < 1.0 for r in self.correlation):
            raise ValueError(f"noise correlation={self.correlation!r}: values in [0, 1)")

    @property
    def active(self) -> bool:
        return self.std[1] > 0.0


def _episode_of(
    rows: dict[str, list], seed: int, success: bool, final_observation: np.ndarray
) -> Demonstrations:
    """One recorded episode from its per-step rows (observations, actions, executed_actions,
    rewards, terminated, truncated, status) and its last observation."""
    return Demonstrations(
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


def record_episode(
    env: TransportEnv,
    policy: Policy,
    seed: int,
    max_steps: int | None = None,
    noise: Noise | None = None,
) -> Demonstrations:
    """Roll out `policy` from `env.reset(seed=seed)`; one episode in the module's schema.

    `max_steps` cuts the episode short (neither terminated nor truncated flags are set then).
    `noise` perturbs the executed actions; its generator is seeded from `seed` alone.
    """
    return record_batch(_OneTeam(env), PerTeam([policy]), [seed], max_steps, noise)[0]


class _OneTeam:
    """A `TransportEnv` with the parts of `TransportVectorEnv`'s interface that `record_batch`
    uses, as a batch of one team."""

    num_envs = 1

    def __init__(self, env: TransportEnv) -> None:
        self.env = env
        self.single_action_space = env.action_space

    def reset(self, *, seed: Sequence[int]) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed[0])
        return obs[None], info

    def step(self, actions: np.ndarray) -> tuple:
        obs, reward, terminated, truncated, info = self.env.step(actions[0])
        info = {"is_success": np.array([info["is_success"]])}
        return obs[None], np.array([reward]), np.array([terminated]), np.array([truncated]), info


def record_batch(
    env: TransportVectorEnv,
    policy: BatchPolicy,
    seeds: Sequence[int],
    max_steps: int | None = None,
    noise: Noise | None = None,
) -> list[Demonstrations]:
    """One episode per team of the batched world, team b from seed `seeds[b]`; each as
    `record_episode` records it (the same noise draws per seed)."""
    B = env.num_envs
    if len(seeds) != B or len(policy) != B:
        raise ValueError(f"record_batch: {len(seeds)} seeds, {len(policy)} policies, {B} teams")
    obs, info = env.reset(seed=[int(s) for s in seeds])
    codes = {name: i for i, name in enumerate(STATUS_NAMES)}
    size = env.single_action_space.shape[0]
    rngs, sigmas, rhos = [], np.zeros(B), np.zeros(B)
    for b, seed in enumerate(seeds):
        policy.reset(b, seed=int(seed))
        rng = np.random.default_rng([int(seed), 0x6E6F697365])
        if noise and noise.active:
            sigmas[b] = rng.uniform(*noise.std)
            rhos[b] = float(rng.choice(noise.correlation))
        rngs.append(rng)
    perturbation = np.zeros((B, size))
    rows: list[dict[str, list]] = [{name: [] for name in _STEP_ARRAYS} for _ in range(B)]
    final = np.zeros((B, obs.shape[1]), np.float32)
    success = np.zeros(B, bool)
    active = np.ones(B, bool)
    while active.any():
        teams = np.flatnonzero(active)
        before = {b: policy.plans(b) for b in teams}
        actions = np.asarray(policy(obs, active), dtype=np.float32)
        executed = actions.copy()
        for b in teams:
            if sigmas[b] > 0.0:
                rho = rhos[b]
                perturbation[b] = rho * perturbation[b] + np.sqrt(1.0 - rho**2) * sigmas[b] * rngs[
                    b
                ].standard_normal(size)
                executed[b] = np.clip(actions[b] + perturbation[b], -1.0, 1.0)
        next_obs, reward, terminated, truncated, info = env.step(executed)
        for b in teams:
            planned = policy.plans(b) > before[b]
            status = policy.last_info(b).get("status", "none") if planned else "none"
            values = (obs[b], actions[b], executed[b], reward[b], terminated[b], truncated[b],
                      codes.get(status, 0))  # fmt: skip
            for name, value in zip(_STEP_ARRAYS, values, strict=True):
                rows[b][name].append(value)
            cut = max_steps is not None and len(rows[b]["rewards"]) >= max_steps
            if terminated[b] or truncated[b] or cut:
                active[b] = False
                final[b] = next_obs[b]
                success[b] = bool(info["is_success"][b])
        obs = next_obs
    return [_episode_of(r, int(seeds[b]), success[b], final[b]) for b, r in enumerate(rows)]


@dataclass(frozen=True)
class CollectSpec:
    """What to roll out: a policy spec on a scenario (a preset name plus overrides)."""

    scenario: str
    policy: str = "fg"
    action_mode: str = "wheels"
    mode: str = "continuous"
    overrides: tuple[tuple[str, Any], ...] = ()
    noise: Noise = Noise()
    batch: int = 1
    """Teams per batched world (one episode each); 1: the single env."""

    def build(self) -> tuple[TransportEnv, Policy]:
        scenario = scenario_from(self.scenario, dict(self.overrides))
        env = TransportEnv(scenario, action_mode=self.action_mode)
        policy = make_policy(self.policy, scenario, action_mode=self.action_mode, mode=self.mode)
        return env, policy

    def build_batch(self, teams: int) -> tuple[TransportVectorEnv, BatchPolicy]:
        """The batched world of `teams` teams and one policy per team."""
        scenario = scenario_from(self.scenario, dict(self.overrides))
        env = TransportVectorEnv(teams, scenario, action_mode=self.action_mode)
        policy = batch_policy(
            [
                make_policy(self.policy, scenario, action_mode=self.action_mode, mode=self.mode)
                for _ in range(teams)
            ]
        )
        return env, policy


_BUILT: tuple[CollectSpec, tuple[TransportEnv, Policy]] | None = None
"""The env and policy of the last spec this process rolled out (built once per collection)."""


def _one_torch_thread(_: CollectSpec) -> None:
    """Each worker process computes on one thread (a worker per core)."""
    import torch

    torch.set_num_threads(1)


def _episode(spec: CollectSpec, seed: int) -> Demonstrations:
    """One episode of `spec`, with the env and policy this process built for it."""
    global _BUILT
    if _BUILT is None or _BUILT[0] != spec:
        _BUILT = (spec, spec.build())
    return record_episode(*_BUILT[1], seed, noise=spec.noise)


_BUILT_BATCH: list[tuple[CollectSpec, int, tuple[TransportVectorEnv, BatchPolicy]]] = []
"""The batched world and policies this process built last, with their spec and team count."""


def _chunk(spec: CollectSpec, seeds: tuple[int, ...]) -> list[Demonstrations]:
    """The episodes of `seeds`, one team each of a batched world."""
    if not _BUILT_BATCH or _BUILT_BATCH[0][:2] != (spec, len(seeds)):
        _BUILT_BATCH[:] = [(spec, len(seeds), spec.build_batch(len(seeds)))]
    return record_batch(*_BUILT_BATCH[0][2], seeds, noise=spec.noise)


def collect(
    spec: CollectSpec,
    seeds: Iterable[int],
    *,
    workers: int | None = 1,
    budget_steps: int | None = None,
    progress: bool = True,
    backend: Backend = "local",
    address: str | None = None,
    on_episode: Callable[[Demonstrations], None] | None = None,
) -> Demonstrations:
    """Roll out `spec` once per seed (in `workers` processes or on Ray); episodes in seed order.

    With `spec.batch` > 1, consecutive seeds run `batch` at a time as the teams of one batched
    world (a task each). With `budget_steps`, stops after the first episode that brings the
    total to the budget. The result depends on the seeds and `spec` only, not on `workers` or
    the backend: each episode (each batch) is a function of its seeds. `on_episode` is called
    with each episode, in seed order, as soon as it is taken.
    """
    seeds = [int(s) for s in seeds]
    bar = tqdm(
        total=budget_steps or len(seeds),
        desc=f"collect {spec.policy} on {spec.scenario}",
        unit="step" if budget_steps else "ep",
        disable=not progress,
    )
    started = time.perf_counter()
    parts: list[Demonstrations] = []
    steps = 0

    def take(part: Demonstrations) -> bool:
        nonlocal steps
        parts.append(part)
        if on_episode is not None:
            on_episode(part)
        steps += part.n_steps
        bar.update(part.n_steps if budget_steps else 1)
        return budget_steps is not None and steps >= budget_steps

    global _BUILT
    learned = spec.policy.partition(":")[0] in LEARNED
    if spec.batch > 1:
        fn: Any = _chunk
        items: list = [tuple(seeds[i : i + spec.batch]) for i in range(0, len(seeds), spec.batch)]
    else:
        fn, items = _episode, seeds
    tasks = run_tasks(fn, spec, items, backend=backend, address=address,
                      workers=max(workers or 1, 1) if backend == "local" else workers,
                      initializer=_one_torch_thread if learned else None,
                      ordered=True)  # fmt: skip
    try:
        done = False
        for _, result in tasks:
            for part in result if spec.batch > 1 else [result]:
                if take(part):
                    done = True  # later episodes are dropped: the data does not depend on timing
                    break
            if done:
                break
    finally:
        tasks.close()
        _BUILT = None
        _BUILT_BATCH.clear()
        bar.close()
    if not parts:
        raise ValueError("collect: no seeds given")
    return with_metadata(spec, parts, time.perf_counter() - started)


def with_metadata(
    spec: CollectSpec, parts: Sequence[Demonstrations], wall: float
) -> Demonstrations:
    """The episodes `parts` of `spec` as one dataset, with its metadata (`wall`: seconds)."""
    seeds = [int(p.episode_seeds[0]) for p in parts]
    scenario = scenario_from(spec.scenario, dict(spec.overrides))
    env = TransportEnv(scenario, action_mode=spec.action_mode)
    metadata = {
        "schema_version": SCHEMA_VERSION,
        "policy": spec.policy,
        "mode": spec.mode,
        "action_mode": spec.action_mode,
        "scenario": spec.scenario,
        "overrides": dict(spec.overrides),
        "noise": {"std": list(spec.noise.std), "correlation": list(spec.noise.correlation)},
        "batch": spec.batch,
        "scenario_config": scenario_config(scenario),
        "seeds": seeds,
        "status_names": list(STATUS_NAMES),
        "observation_slices": {k: [s.start, s.stop] for k, s in env.layout.slices.items()},
        "observation_size": int(env.observation_space.shape[0]),
        "action_size": int(env.action_space.shape[0]),
        "wall_time_s": wall,
        **provenance(),
    }
    demos = Demonstrations.concatenate(parts, metadata)
    demos.metadata["steps"] = demos.n_steps
    demos.metadata["success_rate"] = float(np.mean(demos.episode_success))
    return demos


# --------------------------------------------------------------------------- resumable folder

EPISODES = "episodes"
"""Subfolder of a collection in progress: one ``<seed>.npz`` per finished episode."""
SPEC_FILE = "spec.json"
"""What the collection in progress rolls out (checked on resume)."""


def _spec_record(spec: CollectSpec) -> dict[str, Any]:
    return json.loads(json.dumps({
        "scenario": spec.scenario, "policy": spec.policy, "action_mode": spec.action_mode,
        "mode": spec.mode, "overrides": dict(spec.overrides),
        "noise": {"std": list(spec.noise.std), "correlation": list(spec.noise.correlation)},
    }))  # fmt: skip


def _episode_file(folder: Path, seed: int) -> Path:
    return folder / EPISODES / f"{seed}.npz"


def _save_episode(folder: Path, part: Demonstrations) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **part.arrays())
    with atomic_write(_episode_file(folder, int(part.episode_seeds[0]))) as f:
        f.write(buffer.getvalue())


def _load_episode(path: Path) -> Demonstrations | None:
    """A saved episode, or None if the file is damaged (it is then collected again)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return Demonstrations(**{name: data[name] for name in data.files})
    except (OSError, ValueError, KeyError, EOFError, TypeError, zipfile.BadZipFile):
        return None


def _episodes_of(demos: Demonstrations) -> list[Demonstrations]:
    """The episodes of a dataset, one dataset each."""
    out = []
    for e in range(demos.n_episodes):
        rows = demos.episode(e)
        steps = {name: getattr(demos, name)[rows] for name in _STEP_ARRAYS}
        each = {name: getattr(demos, name)[e : e + 1] for name in _EPISODE_ARRAYS}
        out.append(Demonstrations(**steps, **each, episode_starts=np.zeros(1, np.int64),
                                  episode_lengths=demos.episode_lengths[e : e + 1]))  # fmt: skip
    return out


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
    """`collect` into `folder`, each finished episode kept at once, so an interrupted
    collection continues with ``resume`` where it stopped.

    Episodes are written to ``folder/episodes/<seed>.npz`` as they finish (atomically); the
    dataset (`Demonstrations.save`) is written once every seed is in, then the episode files
    are removed. With ``resume``, the episodes already in the folder (in its episode files, or
    in a finished dataset) are kept and only the other seeds are rolled out (whole batches of
    `spec.batch` seeds): the arrays are those of an uninterrupted collection.

    Raises:
        UsageError: The folder holds a collection and ``resume`` is not given, or it holds
            one of another spec.
    """
    folder = Path(folder)
    seeds = [int(s) for s in seeds]
    record = _spec_record(spec)
    spec_path = folder / EPISODES / SPEC_FILE
    started = folder / DATA_FILE
    if (spec_path.exists() or started.exists()) and not resume:
        raise UsageError(f"{folder} already holds demonstrations; pass --resume to continue "
                         "that collection, or choose another --out")  # fmt: skip
    done: dict[int, Demonstrations] = {}
    if started.exists():
        previous = Demonstrations.load(folder)
        saved = {k: previous.metadata.get(k) for k in record}
        if json.loads(json.dumps(saved)) != record:
            raise UsageError(f"--resume: {folder} holds a collection of another spec "
                             f"({saved} != {record})")  # fmt: skip
        done = {int(p.episode_seeds[0]): p for p in _episodes_of(previous)}
    if spec_path.exists():
        saved = json.loads(spec_path.read_text(encoding="utf-8"))
        if saved != record:
            raise UsageError(f"--resume: {folder} holds a collection of another spec "
                             f"({saved} != {record})")  # fmt: skip
        for path in sorted((folder / EPISODES).glob("*.npz")):
            part = _load_episode(path)
            if part is not None:
                done[int(part.episode_seeds[0])] = part
    with atomic_write(spec_path, "w") as f:
        json.dump(record, f)
    # A batched collection runs consecutive seeds `batch` at a time, and a team's numbers
    # depend (at the rounding level) on its place in the batch: rerun every batch that is not
    # complete, so that the batches are those of an uninterrupted collection.
    size = max(spec.batch, 1)
    batches = [seeds[i : i + size] for i in range(0, len(seeds), size)]
    todo = [s for batch in batches if not all(s in done for s in batch) for s in batch]
    clock = time.perf_counter()
    if todo:
        new = collect(spec, todo, workers=workers, progress=progress, backend=backend,
                      address=address,
                      on_episode=lambda part: _save_episode(folder, part))  # fmt: skip
        done.update({int(p.episode_seeds[0]): p for p in _episodes_of(new)})
    parts = [done[s] for s in seeds]
    demos = with_metadata(spec, parts, time.perf_counter() - clock)
    demos.save(folder)
    shutil.rmtree(folder / EPISODES, ignore_errors=True)
    return demos
