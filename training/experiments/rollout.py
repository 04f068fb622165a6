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
    rows: dict[str, list] = {
        k: [] for k in ("t", "pose", "robots", "alive", "clearance", "contact", "force", "slip")
    }
    frames, plans = [], []
    steps = 0
    offset = env.goal[:2]

    def log() -> None:
        s = env.state
        rows["t"].append(s.time)
        rows["pose"].append(s.payload_pose)
        rows["robots"].append(s.robot_poses[:, :2])
        rows["alive"].append(s.robot_alive)
        rows["clearance"].append(s.clearance)
        rows["contact"].append(s.contact)
        rows["force"].append(s.joint_force)
        rows["slip"].append(np.abs(s.lateral_speed))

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
    solve_time = float(stats.get("solve_time_s", np.nan))
    failures = int(stats.get("failed", 0))
    if record:
        frames.append(env.render())
    pose = np.array(rows["pose"])
    trace = EpisodeTrace(
        times=np.array(rows["t"]),
        centroid_xy=pose[:, :2],
        centroid_heading=pose[:, 2],
        robot_xy=np.array(rows["robots"]),
        alive=np.array(rows["alive"]),
        start_xy=env.start[:2],
        goal_xy=env.goal[:2],
        obstacles=env.obstacles,
        clearance=np.array(rows["clearance"]),
        contacts=np.array(rows["contact"]),
        joint_force=np.array(rows["force"]),
        lateral_speed=np.array(rows["slip"]),
        optimization_time_s=solve_time if np.isfinite(solve_time) else 0.0,
        goal_tolerance=env.scenario.goal_tolerance,
        success=bool(info["is_success"]),
    )
    metrics = summarize_episode(trace)
    metrics.update(
        seed=seed,
        steps=steps,
        sim_time_s=float(rows["t"][-1]),
        wall_time_s=wall,
        solver_failures=failures,
        solver_plans=int(stats.get("plans", 0)),
        truncated=bool(truncated),
    )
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
    keys = ("t", "pose", "robots", "alive", "clearance", "contact", "force", "slip")
    rows: list[dict[str, list]] = [{k: [] for k in keys} for _ in range(B)]
    starts, goals = env.start.copy(), env.goal.copy()
    obstacles = [env.world.obstacles(b).copy() for b in range(B)]

    def log(teams: np.ndarray) -> None:
        s = env.state
        for b in teams:
            row = rows[b]
            row["t"].append(float(s.time[b]))
            row["pose"].append(s.payload_pose[b].copy())
            row["robots"].append(s.robot_poses[b, :, :2].copy())
            row["alive"].append(s.robot_alive[b].copy())
            row["clearance"].append(float(s.clearance[b]))
            row["contact"].append(bool(s.contact[b]))
            row["force"].append(s.joint_force[b].copy())
            row["slip"].append(np.abs(s.lateral_speed[b]))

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
    for b, seed in enumerate(seeds):
        row = rows[b]
        stats = getattr(policy, "experts", None)
        stats = stats[b].stats if stats is not None else {}
        solve_time = float(stats.get("solve_time_s", np.nan))
        pose = np.array(row["pose"])
        trace = EpisodeTrace(
            times=np.array(row["t"]),
            centroid_xy=pose[:, :2],
            centroid_heading=pose[:, 2],
            robot_xy=np.array(row["robots"]),
            alive=np.array(row["alive"]),
            start_xy=starts[b, :2],
            goal_xy=goals[b, :2],
            obstacles=obstacles[b],
            clearance=np.array(row["clearance"]),
            contacts=np.array(row["contact"]),
            joint_force=np.array(row["force"]),
            lateral_speed=np.array(row["slip"]),
            optimization_time_s=solve_time if np.isfinite(solve_time) else 0.0,
            goal_tolerance=env.scenarios[b].goal_tolerance,
            success=bool(success[b]),
        )
        metrics = summarize_episode(trace)
        metrics.update(
            seed=int(seed),
            steps=int(steps[b]),
            sim_time_s=float(row["t"][-1]),
            wall_time_s=float(wall[b]),
            solver_failures=int(stats.get("failed", 0)),
            solver_plans=int(stats.get("plans", 0)),
            truncated=bool(truncated_at_end[b]),
            policy_time_s=float(policy_time[b]),
            policy_max_s=float(policy_max[b]),
        )
        episodes.append(Episode(trace=trace, metrics=metrics))
    return episodes
