"""Steps a batched world for Valgrind's cache model: cache misses per team against B.

The batched world (`open`, 4 robots, a constant wheel command, no obstacles) with B teams in
spaces of `--teams-per-space` teams is stepped for `--steps` env steps, after two to warm up.
Run it under Callgrind with its cache model restricted to Chipmunk's step, the core's caches
given, and divide the misses of the last level by B and by the physics steps (5 per env
step; the warm-up's included):

    valgrind --tool=callgrind --cache-sim=yes --D1=49152,12,64 --LL=1048576,16,64 \\
        --toggle-collect=cpSpaceStep python benchmarks/cache_batch_step.py 1024 64

The counts are those of a model, not of the machine, and they do not depend on its load.

Usage: `python benchmarks/cache_batch_step.py B TEAMS_PER_SPACE [--steps 4]`.
"""

from __future__ import annotations

import argparse

import numpy as np

from mrcap_env.scenario.presets import make_scenario
from mrcap_env.world.batch import BatchWorld


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("batch", type=int, help="teams B")
    p.add_argument("teams_per_space", type=int)
    p.add_argument("--steps", type=int, default=4, help="env steps after the warm-up")
    args = p.parse_args()
    sc = make_scenario("open", time_limit=1e4)
    world = BatchWorld([sc] * args.batch, teams_per_space=args.teams_per_space)
    for b in range(args.batch):
        world.reset_team(b, np.array(sc.start, dtype=float), np.zeros((0, 3)))
    wheels = np.full((args.batch, sc.n_robots, 2), 0.5 * sc.robot.max_wheel_speed)
    for _ in range(2 + args.steps):
        world.step(wheels)
        world.state()
    print(f"B = {args.batch}, Pymunk spaces: {len(world.spaces)}, env steps: {2 + args.steps}")


if __name__ == "__main__":
    main()
