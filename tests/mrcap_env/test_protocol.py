"""The benchmark protocol: disjoint seed ranges, and tiers with their variants as presets."""

from __future__ import annotations

import gymnasium as gym
import pytest

import mrcap_env
from mrcap_env import protocol
from mrcap_env.protocol import (
    DEMO_SEED,
    RL_SEED,
    ROLLOUT_SEED,
    SEED_STRIDE,
    TEST_SEEDS,
    TIERS,
    VALIDATION_SEED,
    VARIANTS,
    run_seeds,
    tier_of,
)


def test_run_seeds_are_disjoint_blocks_of_the_stride() -> None:
    first, second = run_seeds(DEMO_SEED, 3), run_seeds(DEMO_SEED, 4)
    assert len(first) == SEED_STRIDE and first.start == DEMO_SEED + 3 * SEED_STRIDE
    assert first.stop == second.start
    assert not set(run_seeds(ROLLOUT_SEED, 0)) & set(run_seeds(DEMO_SEED, 0))


def test_every_use_has_its_own_range() -> None:
    """The last run seed's block of each training use ends before the next use begins."""
    last = 99
    ranges = [
        TEST_SEEDS,
        range(VALIDATION_SEED, DEMO_SEED),
        range(DEMO_SEED, run_seeds(DEMO_SEED, last).stop),
        range(ROLLOUT_SEED, run_seeds(ROLLOUT_SEED, last).stop),
        range(RL_SEED, run_seeds(RL_SEED, last).stop),
    ]
    for a, b in zip(ranges, ranges[1:], strict=False):
        assert a.stop <= b.start, (a, b)
    with pytest.raises(ValueError, match="seed: 100 must be in 0..99"):
        run_seeds(RL_SEED, 100)


def test_every_tier_and_variant_is_a_preset_with_an_id() -> None:
    for tier in TIERS:
        for name in (tier, *(f"{tier}-{v}" for v in VARIANTS)):
            assert name in mrcap_env.PRESETS and tier_of(name) == tier
            env = gym.make(f"mrcap/Transport-{name}-v0")
            assert env.spec.max_episode_steps == round(
                mrcap_env.TRAINING_TIME_LIMITS[tier] / env.unwrapped.scenario.control_period
            )
            env.close()
    assert tier_of("random-hard-failure") == "random-hard" and tier_of("exp1") is None
    failure = mrcap_env.PRESETS["random-failure"].events
    assert [type(e).__name__ for e in failure] == ["RobotFailure"]
    assert mrcap_env.PRESETS["open-noise"].noise.position_std > 0


def test_an_unknown_tier_gets_a_hint() -> None:
    with pytest.raises(mrcap_env.errors.UsageError, match="did you mean 'random-hard'"):
        mrcap_env.make_scenario("random-hrad")


def test_the_protocol_module_is_light() -> None:
    assert not [name for name in vars(protocol) if name in ("np", "numpy", "gym")]
