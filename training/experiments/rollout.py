"""Run episodes of a policy on `mrcap/Transport-v0` (one env, or every team of a batched world)
and record what the metrics need."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.errors import UsageError
from mrcap_env.metrics.episode import EpisodeTrace, summarize_episode
from mrcap_env.recorder import TraceRecorder
from policies.batch import BatchPolicy
from policies.catalog import Policy


@dataclass
class Episode:
    """A finished episode: its trace, summary metrics, solver failures and optional frames."""

    trace: EpisodeTrace
    metrics: dict[str, Any]
    frames: list[np.ndarray] = field(default_factory=list)
    planned_paths: list[np.ndarray] = field(default_factory=list)


def run_episode(
    env: TransportEnv, policy: Policy, seed: int, *, record: bool = False, frame_every: int = 10
) -> Episode:
    """Roll out `policy` from `env.reset(seed=seed)` until termination or truncation.

    Solver time is the policy's own (`last_info["solve_time_s"]` summed), so it excludes
    physics. With `record`, every `frame_every`-th step is rendered (needs rgb_array mode).
    """
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    recorder = TraceRecorder(1)
    frames, plans = [], []
    steps = 0
    offset = env.goal[:2]

    def log() -> None:
        recorder.log(env.state.batch())

    log()
    wall = time.perf_counter()
    while True:
        action = policy(obs)
        if not np.all(np.isfinite(np.asarray(action, dtype=float))):
            raise UsageError(
                f"the policy ({type(policy).__name__}) returned a non-finite action at step "
                f"{steps} (t = {env.state.time:.2f} s, seed {seed}): it diverged, e.g. after "
                "a disturbance or failure larger than it can recover from"
            )
        plan = getattr(policy, "last_plan", None)
        if plan is not None:
            env.planned_path = plan + offset
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        log()
        if record and steps % frame_every == 1:
            frames.append(env.render())
            if plan is not None:
                plans.append(plan + offset)
        if terminated or truncated:
            break
    wall = time.perf_counter() - wall
    stats = getattr(policy, "stats", {})
    if record:
        frames.append(env.render())
    layout = (env.start, env.goal, env.obstacles, env.scenario.goal_tolerance)
    run = (seed, steps, wall, bool(truncated))
    trace, metrics = _summary(recorder, 0, layout, stats, bool(info["is_success"]), run)
    return Episode(trace=trace, metrics=metrics, frames=frames, planned_paths=plans)


def run_batch_episodes(
    env: TransportVectorEnv, policy: BatchPolicy, seeds: Sequence[int]
) -> list[Episode]:
    """`run_episode` for every team of a batched world at once: team b from `seeds[b]`.

    Each episode's metrics are `run_episode`'s; its `wall_time_s` is the batch's wall time
    shared among the teams still running at each step, and `policy_time_s` (`policy_max_s`:
    its largest step) the same share of the batched policy calls.
    """
    B = env.num_envs
    if len(seeds) != B or len(policy) != B:
        raise ValueError(
            f"run_batch_episodes: {len(seeds)} seeds, {len(policy)} policies, {B} teams"
        )
    obs, info = env.reset(seed=[int(s) for s in seeds])
    for b, seed in enumerate(seeds):
        policy.reset(b, seed=int(seed))
    recorder = TraceRecorder(B)
    starts, goals = env.start.copy(), env.goal.copy()
    obstacles = [env.world.obstacles(b).copy() for b in range(B)]

    def log(teams: np.ndarray) -> None:
        recorder.log(env.state, teams)

    active = np.ones(B, bool)
    log(np.flatnonzero(active))
    steps = np.zeros(B, int)
    wall, policy_time, policy_max = np.zeros(B), np.zeros(B), np.zeros(B)
    success, truncated_at_end = np.zeros(B, bool), np.zeros(B, bool)
    while active.any():
        teams = np.flatnonzero(active)
        started = time.perf_counter()
        actions = policy(obs, active)
        acted = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(actions)
        log(teams)
        spent = time.perf_counter() - started
        wall[teams] += spent / len(teams)
        share = (acted - started) / len(teams)
        policy_time[teams] += share
        policy_max[teams] = np.maximum(policy_max[teams], share)
        steps[teams] += 1
        for b in teams:
            if terminated[b] or truncated[b]:
                active[b] = False
                success[b] = bool(info["is_success"][b])
                truncated_at_end[b] = bool(truncated[b])
    episodes = []
    experts = getattr(policy, "experts", None)
    for b, seed in enumerate(seeds):
        stats = experts[b].stats if experts is not None else {}
        layout = (starts[b], goals[b], obstacles[b], env.scenarios[b].goal_tolerance)
        run = (int(seed), int(steps[b]), float(wall[b]), bool(truncated_at_end[b]))
        trace, metrics = _summary(recorder, b, layout, stats, bool(success[b]), run)
        metrics.update(policy_time_s=float(policy_time[b]), policy_max_s=float(policy_max[b]))
        episodes.append(Episode(trace=trace, metrics=metrics))
    return episodes


def _summary(
    recorder: TraceRecorder,
    b: int,
    layout: tuple,
    stats: dict[str, Any],
    success: bool,
    run: tuple[int, int, float, bool],
) -> tuple[EpisodeTrace, dict[str, Any]]:
    """Team b's trace and metrics: `layout` its episode's (start, goal, obstacles, goal
    tolerance), `stats` its policy's solver counts, `run` (seed, steps, wall time [s],
    truncated)."""
    seed, steps, wall, truncated = run
    start, goal, obstacles, tolerance = layout
    solve_time = float(stats.get("solve_time_s", np.nan))
    trace = recorder.trace(
        b,
        start=start,
        goal=goal,
        obstacles=obstacles,
        goal_tolerance=tolerance,
        success=success,
        optimization_time_s=solve_time if np.isfinite(solve_time) else 0.0,
    )
    metrics = summarize_episode(trace)
    metrics.update(
        seed=seed,
        steps=steps,
        sim_time_s=float(recorder.sim_time(b)),
        wall_time_s=wall,
        solver_failures=int(stats.get("failed", 0)),
        solver_plans=int(stats.get("plans", 0)),
        truncated=truncated,
    )
    return trace, metrics
