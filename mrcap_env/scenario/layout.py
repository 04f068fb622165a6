"""The start, goal and obstacles of one episode: drawn (a random `layout`) or as written.

`TransportEnv.reset` and the pure kinematic simulation both take them from here, so a
kinematic run with seed s sees the layout the env draws at ``reset(seed=s)``.
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding

from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.presets import sample_layout


def episode_layout(
    scenario: Scenario, rng: np.random.Generator, *, jitter: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start (3,) [m, m, rad], goal (3,) [m, m, rad], obstacles (M, 3) [m]) of an episode.

    Args:
        scenario: A random `layout` is drawn with `sample_layout`; else its fixed start, goal
            and obstacles are copied.
        rng: The episode's generator.
        jitter: Shift a fixed start by the scenario's `start_jitter` (drawn from `rng`).
    """
    if scenario.layout is not None:
        return sample_layout(scenario, rng)
    start = np.array(scenario.start, dtype=float)
    goal = np.array(scenario.goal, dtype=float)
    obstacles = np.array(scenario.obstacles, dtype=float).reshape(-1, 3)
    if jitter and scenario.start_jitter > 0:
        start[:2] += rng.uniform(-scenario.start_jitter, scenario.start_jitter, 2)
    return start, goal, obstacles


def seeded_layout(
    scenario: Scenario, seed: int, *, jitter: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`episode_layout` with the generator `TransportEnv.reset(seed=seed)` makes."""
    rng, _ = seeding.np_random(seed)
    return episode_layout(scenario, rng, jitter=jitter)


__all__ = ["episode_layout", "seeded_layout"]
