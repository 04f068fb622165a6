"""Expert demonstrations: roll out a policy, save an NPZ with a documented schema.

`mrcap collect --policy fg --scenario random --episodes 100 --seed 1000 --out demos/NAME`
writes `demos/NAME/demos.npz` (the data, with its metadata inside) and
`demos/NAME/metadata.json` (a readable copy of the metadata). Both are written atomically,
and only after the last episode: an interrupted collection leaves the previous files as they
were and never a half-written file.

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
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.presets import make_scenario
from policies.catalog import Policy, make_policy
from policies.learned.loaders import ALGOS as LEARNED
from training.common.atomic import atomic_write
from training.common.backend import run_tasks
from training.common.provenance import provenance, scenario_config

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
        with np.load(path, allow_pickle=False) as data:
            metadata = json.loads(str(data["metadata"]))
            version = metadata.get("schema_version")
            if version != SCHEMA_VERSION:
                raise ValueError(f"{path}: schema_version {version!r}, expected {SCHEMA_VERSION}")
            names = (*_STEP_ARRAYS, "episode_starts", "episode_lengths", *_EPISODE_ARRAYS)
            return cls(**{name: data[name] for name in names}, metadata=metadata)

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
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    rows: dict[str, list] = {name: [] for name in _STEP_ARRAYS}
    codes = {name: i for i, name in enumerate(STATUS_NAMES)}
    rng = np.random.default_rng([seed, 0x6E6F697365])
    sigma = rng.uniform(*noise.std) if noise and noise.active else 0.0
    rho = float(rng.choice(noise.correlation)) if noise and noise.active else 0.0
    perturbation = np.zeros(env.action_space.shape)
    while True:
        plans = getattr(policy, "stats", {}).get("plans", 0)
        action = np.asarray(policy(obs), dtype=np.float32)
        planned = getattr(policy, "stats", {}).get("plans", 0) > plans
        status = policy.last_info.get("status", "none") if planned else "none"
        executed = action
        if sigma > 0.0:
            perturbation = rho * perturbation + np.sqrt(1.0 - rho**2) * sigma * rng.standard_normal(
                action.shape
            )
            executed = np.clip(action + perturbation, -1.0, 1.0).astype(np.float32)
        next_obs, reward, terminated, truncated, info = env.step(executed)
        values = (obs, action, executed, reward, terminated, truncated, codes.get(status, 0))
        for name, value in zip(_STEP_ARRAYS, values, strict=True):
            rows[name].append(value)
        obs = next_obs
        if terminated or truncated or (max_steps is not None and len(rows["rewards"]) >= max_steps):
            break
    n = len(rows["rewards"])
    return Demonstrations(
        observations=np.asarray(rows["observations"], dtype=np.float32),
        actions=np.asarray(rows["actions"], dtype=np.float32),
        executed_actions=np.asarray(rows["executed_actions"], dtype=np.float32),
        rewards=np.asarray(rows["rewards"], dtype=np.float32),
        terminated=np.asarray(rows["terminated"], dtype=bool),
        truncated=np.asarray(rows["truncated"], dtype=bool),
        status=np.asarray(rows["status"], dtype=np.int8),
        episode_starts=np.zeros(1, dtype=np.int64),
        episode_lengths=np.array([n], dtype=np.int64),
        episode_seeds=np.array([seed], dtype=np.int64),
        episode_success=np.array([bool(info["is_success"])]),
        final_observations=np.asarray(obs, dtype=np.float32)[None],
    )


@dataclass(frozen=True)
class CollectSpec:
    """What to roll out: a policy spec on a scenario (a preset name plus overrides)."""

    scenario: str
    policy: str = "fg"
    action_mode: str = "wheels"
    mode: str = "continuous"
    overrides: tuple[tuple[str, Any], ...] = ()
    noise: Noise = Noise()

    def build(self) -> tuple[TransportEnv, Policy]:
        scenario = make_scenario(self.scenario, **dict(self.overrides))
        env = TransportEnv(scenario, action_mode=self.action_mode)
        policy = make_policy(self.policy, scenario, action_mode=self.action_mode, mode=self.mode)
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


def collect(
    spec: CollectSpec,
    seeds: Iterable[int],
    *,
    workers: int = 1,
    budget_steps: int | None = None,
    progress: bool = True,
) -> Demonstrations:
    """Roll out `spec` once per seed (in `workers` processes); episodes in seed order.

    With `budget_steps`, stops after the first episode that brings the total to the budget.
    The result does not depend on `workers`: each episode is a function of its seed.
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
        steps += part.n_steps
        bar.update(part.n_steps if budget_steps else 1)
        return budget_steps is not None and steps >= budget_steps

    global _BUILT
    learned = spec.policy.partition(":")[0] in LEARNED
    tasks = run_tasks(_episode, spec, seeds, backend="local", workers=max(workers, 1),
                      initializer=_one_torch_thread if learned else None,
                      ordered=True)  # fmt: skip
    try:
        for _, part in tasks:
            if take(part):
                break  # later episodes are dropped: the data does not depend on timing
    finally:
        tasks.close()
        _BUILT = None
        bar.close()
    if not parts:
        raise ValueError("collect: no seeds given")
    seeds = [int(p.episode_seeds[0]) for p in parts]
    wall = time.perf_counter() - started
    scenario = make_scenario(spec.scenario, **dict(spec.overrides))
    env = TransportEnv(scenario, action_mode=spec.action_mode)
    metadata = {
        "schema_version": SCHEMA_VERSION,
        "policy": spec.policy,
        "mode": spec.mode,
        "action_mode": spec.action_mode,
        "scenario": spec.scenario,
        "overrides": dict(spec.overrides),
        "noise": {"std": list(spec.noise.std), "correlation": list(spec.noise.correlation)},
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
