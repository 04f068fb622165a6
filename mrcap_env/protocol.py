"""The benchmark protocol: task tiers and the disjoint seed ranges of training and testing.

A seed names one episode's layout (`env.reset(seed=s)`), so two uses that never share a seed
never share a first layout. Each use has its own range; a training run with seed S takes the
block `run_seeds(base, S)` of its range, so runs with different seeds draw different episodes
too (docs/benchmark.md).

| range | use |
|---|---|
| `TEST_SEEDS` | `mrcap evaluate`, `mrcap scoreboard` (held-out test layouts) |
| `VALIDATION_SEED` + | the periodic evaluation during training (model selection) |
| `DEMO_SEED` + | the expert's demonstrations of BC and DAgger |
| `ROLLOUT_SEED` + | DAgger's learner rollouts |
| `RL_SEED` + | the training envs' resets of the RL learners |
"""

from __future__ import annotations

TEST_SEEDS = range(0, 100_000)
"""Seeds of the held-out test layouts; the scoreboard's default is the first 50."""
VALIDATION_SEED = 100_000
"""First seed of the periodic evaluation during training."""
DEMO_SEED = 1_000_000
"""First seed of the expert's demonstrations (`run_seeds(DEMO_SEED, S)` for run seed S)."""
ROLLOUT_SEED = 2_000_000
"""First seed of DAgger's learner rollouts."""
RL_SEED = 3_000_000
"""First seed of the RL training envs: env i of run S resets first with seed
`run_seeds(RL_SEED, S).start + i`, then continues its own random stream."""
SEED_STRIDE = 10_000
"""Episode seeds per run seed: the runs with seeds S and S + 1 draw disjoint blocks."""

TIERS = ("open", "random", "random-hard")
"""The task tiers, each one step harder: no obstacles; a random pole field; a denser, narrower
field whose gaps a team may need to turn to pass."""
VARIANTS = ("disturbance", "failure", "noise")
"""The paper's events, as variants of every tier (preset `TIER-VARIANT`): a 0.40 m push at
20 s, robot 1 detached at 20 s, and the Gazebo-like sensor and actuator noise."""


MAX_SEED = 2**63
"""Seeds are integers in [0, MAX_SEED), as the command line takes them."""


def check_seed(seed: object, where: str = "seed") -> int | None:
    """`seed` as an int (or None), or a ValueError naming `where` (`reset(seed=1.5)`).

    NumPy takes any integer >= 0, Gymnasium refuses a float with a message that names no
    argument; a bool is refused too (`seed=True` is a mistake, not seed 1).
    """
    if seed is None:
        return None
    integral = type(seed).__name__ != "bool" and hasattr(seed, "__index__")
    if not integral or not 0 <= int(seed) < MAX_SEED:  # type: ignore[call-overload]
        raise ValueError(f"{where}={seed!r}: expected None or an integer in [0, 2**63)")
    return int(seed)  # type: ignore[call-overload]


def run_seeds(base: int, seed: int) -> range:
    """The episode seeds base + SEED_STRIDE * seed + i, 0 <= i < SEED_STRIDE, of run `seed`."""
    if not 0 <= seed < 100:
        raise ValueError(f"seed: {seed} must be in 0..99 (the runs' seed blocks are disjoint)")
    first = base + SEED_STRIDE * seed
    return range(first, first + SEED_STRIDE)


def tier_of(preset: str) -> str | None:
    """The tier of a tier preset or of one of its variants (`random-hard-failure` ->
    `random-hard`); None for any other name."""
    for tier in sorted(TIERS, key=len, reverse=True):
        if preset == tier or preset in (f"{tier}-{v}" for v in VARIANTS):
            return tier
    return None
