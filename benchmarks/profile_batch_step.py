"""Where a batched env step goes: its parts timed in place, and the cost of team resets.

The vector env (`gym.make_vec`, `open`, 4 robots, a constant wheel action, no time limit in
reach) is stepped with the world's parts wrapped in timers: the physics (each Pymunk space's
`step`; `--robots-per-space` overrides `mrcap_env.world.batch.ROBOTS_PER_SPACE`), the
drive (the control bodies' velocities from the robots' headings), the pin impulses, the
measurement (`state`), the observation and the info; then the physics alone, for as many
physics steps. Then the extra time of a step after k teams were reset (k = 1, 16, B), reset
included, against the step right after it. All times are medians over `--blocks` blocks, per
env step, in ms.

Usage: `python benchmarks/profile_batch_step.py [--batch 256] [--steps 20] [--blocks 5]
[--robots-per-space N]`.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import gymnasium as gym
import numpy as np

import mrcap_env
import mrcap_env.world.batch


def _timed(owner: object, name: str, totals: dict[str, float], label: str) -> None:
    """Replace `owner.name` by a wrapper adding its wall time to `totals[label]`."""
    inner = getattr(owner, name)

    def wrapper(*args, **kwargs):
        started = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            totals[label] += time.perf_counter() - started

    wrapper.__wrapped__ = inner
    setattr(owner, name, wrapper)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--steps", type=int, default=20, help="env steps per block")
    p.add_argument("--blocks", type=int, default=5)
    p.add_argument("--robots-per-space", type=int, help="robots per Pymunk space [default]")
    args = p.parse_args()
    if args.robots_per_space:
        mrcap_env.world.batch.ROBOTS_PER_SPACE = args.robots_per_space
    env = gym.make_vec(
        mrcap_env.ENV_ID,
        num_envs=args.batch,
        vectorization_mode="vector_entry_point",
        scenario="open",
        time_limit=1e4,
    )
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    env.step(action)
    vector, world = env.unwrapped, env.unwrapped.world
    totals: dict[str, float] = defaultdict(float)
    for space in world.spaces:
        _timed(space, "step", totals, "physics")
    for owner, name, label in [
        (world, "_drive", "drive"),
        (world._pins, "read", "pin impulses"),
        (world, "state", "state"),
        (vector, "_observe", "observation"),
        (vector, "_info", "info"),
    ]:
        _timed(owner, name, totals, label)
    blocks: dict[str, list[float]] = defaultdict(list)
    for _ in range(args.blocks):
        totals.clear()
        started = time.perf_counter()
        for _ in range(args.steps):
            env.step(action)
        blocks["env step"].append(time.perf_counter() - started)
        for label, seconds in totals.items():
            blocks[label].append(seconds)
    for space in world.spaces:
        del space.step  # the timer: Pymunk's own method again
    for _ in range(args.blocks):
        started = time.perf_counter()
        for _ in range(args.steps * world.substeps):
            world.step_physics()
        blocks["physics alone"].append(time.perf_counter() - started)
    print(
        f"B = {args.batch}, 4 robots, {len(world.spaces)} Pymunk spaces: ms per env step "
        f"(median of {args.blocks} blocks)"
    )
    for label, values in blocks.items():
        print(f"  {label:14s} {np.median(values) / args.steps * 1e3:8.2f}")
    for k in sorted({1, 16, args.batch}):
        extra = []
        for _ in range(args.blocks):
            started = time.perf_counter()
            for b in range(k):
                vector._reset_team(b)
            env.step(action)
            middle = time.perf_counter()
            env.step(action)  # a step without resets, right after
            extra.append(2 * middle - started - time.perf_counter())
        print(f"  {k:4d} team resets: {np.median(extra) * 1e3:8.2f} ms more than a step")


if __name__ == "__main__":
    main()
