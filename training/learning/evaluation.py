"""Evaluation of a policy on a fixed list of seeds (the periodic evaluation of `mrcap train`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics.episode import summarize_many
from policies.catalog import Policy
from training.experiments.rollout import run_episode
from training.learning.runs import run_scenario


def evaluate_on_seeds(
    config: dict[str, Any], policy: Policy, first_seed: int, episodes: int
) -> dict[str, Any]:
    """Run `policy` on the run's scenario (without the RL training env's `env_kwargs`), seeds
    `first_seed .. first_seed + episodes - 1`; a compact summary."""
    env = TransportEnv(run_scenario(config), action_mode=config["action_mode"])
    started = time.perf_counter()
    records = [run_episode(env, policy, first_seed + i).metrics for i in range(episodes)]
    env.close()
    summary = summarize_many(records)
    steps = sum(r["steps"] for r in records)

    def mean(key: str) -> float:
        return float(summary[key]["mean"])

    return {
        "episodes": episodes,
        "first_seed": first_seed,
        "success_rate": float(summary["success"]["rate"]),
        "distance_to_goal_m": mean("distance_to_goal_m"),
        "time_to_goal_s": mean("time_to_goal_s"),
        "collisions": mean("collisions"),
        "mean_steps": steps / episodes,
        "eval_wall_time_s": time.perf_counter() - started,
        "successes": [int(r["success"]) for r in records],
        "final_distances_m": [float(np.round(r["distance_to_goal_m"], 4)) for r in records],
    }
