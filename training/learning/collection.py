"""Collecting demonstrations: roll out a policy per seed and record each episode in the
schema of `training.learning.demos`.

`mrcap collect --policy fg --scenario random --episodes 100 --seed 1000 --out demos/NAME`
writes `demos/NAME/demos.npz` and `demos/NAME/metadata.json` (`Demonstrations.save`) only
after the last episode: an interrupted collection never leaves a half-written file. Each
finished episode is kept at once in `demos/NAME/episodes/` (`collect_to_folder`), so
`mrcap collect ... --resume` continues an interrupted collection with the seeds still missing,
and adds the seeds it is given to a finished one (`training.learning.collection_folder`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.envs.vector import TransportVectorEnv
from policies.batch import BatchPolicy, PerTeam, batch_policy
from policies.catalog import Policy, make_policy
from policies.learned.loaders import ALGOS as LEARNED
from training.common.backend import Backend, run_tasks
from training.common.provenance import provenance, scenario_config
from training.common.scenarios import scenario_from
from training.learning.demos import SCHEMA_VERSION, STATUS_NAMES, STEP_ARRAYS, Demonstrations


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
        if len(self.std) != 2 or not all(isinstance(v, int | float) for v in self.std):
            raise ValueError(f"noise std={self.std!r}: expected (low, high)")
        lo, hi = self.std
        if not 0.0 <= lo <= hi < math.inf:
            raise ValueError(f"noise std={self.std!r}: needs 0 <= low <= high, finite")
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
    rows: list[dict[str, list]] = [{name: [] for name in STEP_ARRAYS} for _ in range(B)]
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
            for name, value in zip(STEP_ARRAYS, values, strict=True):
                rows[b][name].append(value)
            cut = max_steps is not None and len(rows[b]["rewards"]) >= max_steps
            if terminated[b] or truncated[b] or cut:
                active[b] = False
                final[b] = next_obs[b]
                success[b] = bool(info["is_success"][b])
        obs = next_obs
    return [
        Demonstrations.from_rows(r, int(seeds[b]), success[b], final[b]) for b, r in enumerate(rows)
    ]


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
