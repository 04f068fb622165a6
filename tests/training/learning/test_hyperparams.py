"""Run seeds: each run seed owns its own block of episode seeds."""

from __future__ import annotations

from training.learning.hyperparams import DEMO_SEED, ROLLOUT_SEED, SEED_STRIDE, run_seeds


def test_run_seeds_are_disjoint_blocks_of_the_stride() -> None:
    first, second = run_seeds(DEMO_SEED, 3), run_seeds(DEMO_SEED, 4)
    assert len(first) == SEED_STRIDE and first.start == DEMO_SEED + 3 * SEED_STRIDE
    assert first.stop == second.start
    assert not set(run_seeds(ROLLOUT_SEED, 0)) & set(run_seeds(DEMO_SEED, 0))
