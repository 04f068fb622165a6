"""Env steps/s of `mrcap/Transport-v0` beside the raw Pymunk rate of the same world.

For each team size the env (wheels action mode, one constant action, `open` scenario, the grid
formation above 8 robots) is stepped through `gym.make`; then the same world's `space.step`
alone is timed for the same number of physics steps per env step (the control bodies keep the
velocities they last had, so the team keeps driving). The ratio env-step cost / physics cost is
the overhead of the drive and the measurements; the target is at most 2.

Usage: `python benchmarks/bench_env.py [--steps 2000] [--robots 4 16 64 128] [--repeats 3]`.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import mrcap_env


def make_env(n_robots: int) -> gym.Env:
    """The benchmark env: `open`, n robots, grid formation above 8, no time limit in reach."""
    formation = "grid" if n_robots > 8 else "square"
    return gym.make(mrcap_env.ENV_ID, scenario="open", n_robots=n_robots, formation=formation,
                    time_limit=1e6)


def time_env(env: gym.Env, steps: int) -> float:
    """Seconds per env step for a constant wheel action."""
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - start) / steps


def time_physics(env: gym.Env, steps: int) -> float:
    """Seconds of `space.step` alone per env step (the same number of substeps)."""
    world = env.unwrapped.world
    space, dt = world.space, env.unwrapped.scenario.dt
    substeps = env.unwrapped.scenario.substeps
    start = time.perf_counter()
    for _ in range(steps * substeps):
        space.step(dt)
    return (time.perf_counter() - start) / steps


def bench(n_robots: int, steps: int, repeats: int) -> dict[str, float]:
    """Median over `repeats` of the env and physics costs per env step [s]."""
    env = make_env(n_robots)
    env.reset(seed=0)
    time_env(env, max(10, steps // 10))  # warm-up: the drives reach their commanded speed
    env_cost, physics_cost = [], []
    for _ in range(repeats):
        env_cost.append(time_env(env, steps))
        physics_cost.append(time_physics(env, steps))
    world = env.unwrapped.world
    env.close()
    return {
        "robots": n_robots,
        "bodies": len(world.space.bodies),
        "substeps": env.unwrapped.scenario.substeps,
        "env": statistics.median(env_cost),
        "physics": statistics.median(physics_cost),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="env steps per timed block")
    parser.add_argument("--robots", type=int, nargs="+", default=[4, 16, 64, 128])
    parser.add_argument("--repeats", type=int, default=3, help="timed blocks (median)")
    args = parser.parse_args()
    rows = [bench(n, args.steps, args.repeats) for n in tqdm(args.robots, desc="team sizes")]
    header = (f"{'robots':>6} {'bodies':>6} {'substeps':>8} {'env steps/s':>12} "
              f"{'env µs/step':>12} {'physics µs/step':>16} {'physics steps/s':>16} {'ratio':>6}")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r['robots']:>6} {r['bodies']:>6} {r['substeps']:>8} {1 / r['env']:>12,.0f} "
              f"{r['env'] * 1e6:>12.1f} {r['physics'] * 1e6:>16.1f} "
              f"{r['substeps'] / r['physics']:>16,.0f} {r['env'] / r['physics']:>6.2f}")
    print("physics µs/step: `space.step` alone for one env step's substeps; "
          "physics steps/s: single `space.step` calls per second; ratio: env / physics cost.")


if __name__ == "__main__":
    main()
