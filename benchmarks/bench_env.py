"""Env steps/s of `mrcap/Transport-v0` beside the raw Pymunk rate of the same world.

For each team size the env (wheels action mode, one constant action, `open` scenario, the grid
formation above 8 robots) is stepped through `gym.make`; then the same world's `space.step`
alone is timed for the same number of physics steps per env step (the control bodies keep the
velocities they last had, so the team keeps driving). The ratio env-step cost / physics cost is
the overhead of the drive and the measurements; the target is at most 2.

Usage: `python benchmarks/bench_env.py [--steps 2000] [--robots 4 16 64 128] [--repeats 5]`.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import mrcap_env


def make_env(n_robots: int) -> gym.Env:
    """The benchmark env: `open`, n robots, grid formation above 8, no time limit in reach."""
    formation = "grid" if n_robots > 8 else "square"
    return gym.make(
        mrcap_env.ENV_ID, scenario="open", n_robots=n_robots, formation=formation, time_limit=1e6
    )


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
    """Best of `repeats` timed blocks of the env and the physics costs per env step [s].

    The best block is the least disturbed by other processes on a shared machine; env and
    physics blocks alternate, so both see the same conditions.
    """
    env = make_env(n_robots)
    env.reset(seed=0)
    time_env(env, max(10, steps // 10))  # warm-up: the drives reach their commanded speed
    env_cost, physics_cost = [], []
    for _ in range(repeats):
        env_cost.append(time_env(env, steps))
        physics_cost.append(time_physics(env, steps))
    world = env.unwrapped.world
    row = {
        "robots": n_robots,
        "bodies": len(world.space.bodies),
        "substeps": env.unwrapped.scenario.substeps,
        "env": min(env_cost),
        "physics": min(physics_cost),
    }
    env.close()
    return row


COLUMNS = (
    "robots",
    "bodies",
    "env steps/s",
    "env µs/step",
    "physics µs/step",
    "physics steps/s",
    "overhead µs/step",
    "ratio",
)


def table(rows: list[dict[str, float]]) -> str:
    """The results as a Markdown table."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---:|" * len(COLUMNS)]
    for r in rows:
        cells = (
            f"{r['robots']}",
            f"{r['bodies']}",
            f"{1 / r['env']:,.0f}",
            f"{r['env'] * 1e6:.1f}",
            f"{r['physics'] * 1e6:.1f}",
            f"{r['substeps'] / r['physics']:,.0f}",
            f"{(r['env'] - r['physics']) * 1e6:.1f}",
            f"{r['env'] / r['physics']:.2f}",
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="env steps per timed block")
    parser.add_argument("--robots", type=int, nargs="+", default=[4, 16, 64, 128])
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks (best is kept)")
    args = parser.parse_args()
    rows = [bench(n, args.steps, args.repeats) for n in tqdm(args.robots, desc="team sizes")]
    print(table(rows))
    substeps = rows[0]["substeps"]
    print(
        f"\nBest of {args.repeats} blocks of {args.steps} env steps ({substeps} physics steps "
        "each). physics: `space.step` alone for the same number of physics steps; physics "
        "steps/s: single `space.step` calls; overhead: drive + measurement + env bookkeeping; "
        "ratio: env step cost / physics cost (target <= 2)."
    )


if __name__ == "__main__":
    main()
