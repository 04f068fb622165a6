"""SB3 on the batched world: the VecEnv contract, episode statistics and a tiny PPO run."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from stable_baselines3 import PPO

from mrcap_env.scenario.presets import make_scenario
from training.learning.batch_vec_env import BatchVecEnv, SubprocBatchVecEnv

TINY = {"n_robots": 2, "goal": [1.0, 0.0, 0.0], "time_limit": 20.0, "start_jitter": 0.1}
"""The tiny `open` of the learning tests (without planner settings)."""


def tiny(**overrides) -> BatchVecEnv:
    return BatchVecEnv(make_scenario("open", **{**TINY, **overrides}), 3, action_mode="twist")


def test_episode_end_reports_monitor_statistics_and_the_terminal_observation() -> None:
    env = tiny(time_limit=0.5)
    env.seed(0)
    obs = env.reset()
    assert obs.shape == (3, *env.observation_space.shape)
    total = np.zeros(3)
    action = np.tile([[0.5, 0.0, 0.0]], (3, 1)).astype(np.float32)
    for _ in range(5):
        obs, rewards, dones, infos = env.step(action)
        total += rewards
    assert dones.all()
    for b, info in enumerate(infos):
        assert info["TimeLimit.truncated"] and info["episode"]["l"] == 5
        assert info["episode"]["r"] == np.float32(total[b]) or np.isclose(
            info["episode"]["r"], total[b], atol=1e-5
        )
        assert not np.array_equal(info["terminal_observation"], obs[b])
    layout = env.env.layout
    assert np.all(layout.get(obs, "time_left") == 1.0)


def test_seed_makes_resets_reproducible() -> None:
    first, second = tiny(), tiny()
    first.seed(4)
    second.seed(4)
    assert np.array_equal(first.reset(), second.reset())


def test_ppo_trains_on_the_batched_world() -> None:
    env = tiny(time_limit=2.0)
    env.seed(0)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=48, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=192)
    assert model.num_timesteps >= 192
    assert len(model.ep_info_buffer) > 0 and "r" in model.ep_info_buffer[0]


@pytest.mark.slow
def test_worker_processes_give_the_episodes_of_one_batch() -> None:
    """Two SB3 worker processes of 2 teams each see what one process of 4 teams sees."""
    make = functools.partial(BatchVecEnv, "open", 2, time_limit=0.5, start_jitter=0.3)
    spread = SubprocBatchVecEnv(make, 2)
    try:
        one = BatchVecEnv("open", 4, time_limit=0.5, start_jitter=0.3)
        assert spread.num_envs == 4 and spread.observation_space == one.observation_space
        for venv in (spread, one):
            venv.seed(5)
        np.testing.assert_allclose(spread.reset(), one.reset(), atol=1e-5)
        actions = np.random.default_rng(0).uniform(-1, 1, (7, 4, 8)).astype(np.float32)
        ended = []
        for action in actions:
            obs, rewards, dones, infos = spread.step(action)
            o_obs, o_rewards, o_dones, o_infos = one.step(action)
            np.testing.assert_allclose(obs, o_obs, atol=1e-5)
            np.testing.assert_allclose(rewards, o_rewards, atol=1e-5)
            assert np.array_equal(dones, o_dones)
            assert [sorted(i) for i in infos] == [sorted(i) for i in o_infos]
            ended.append(dones.all())
        assert ended == [False] * 4 + [True, False, False]  # the 0.5 s time limit
        assert spread.get_attr("num_envs") == [2, 2, 2, 2]
    finally:
        spread.close()
