"""Run one episode of a policy on `mrcap/Transport-v0` and record what the metrics need."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.errors import UsageError
from mrcap_env.metrics.episode import EpisodeTrace, summarize_episode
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
