"""Stable-Baselines3 and sb3-contrib on an id, as their docs use them: `check_env`,
`make_vec_env`, each algorithm for continuous actions, `VecNormalize`, `EvalCallback`."""

from __future__ import annotations

import gymnasium as gym
import pytest
from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import mrcap_env

TINY = "mrcap/Transport-tiny-twist-v0"
HORIZON = mrcap_env.ENV_IDS[TINY]["max_episode_steps"]


@pytest.mark.parametrize("env_id", [TINY, "mrcap/Transport-hw-failure-v0"])
def test_sb3_check_env_passes(env_id: str) -> None:
    check_env(gym.make(env_id).unwrapped, warn=True)


def _algorithms() -> list:
    from sb3_contrib import TQC, TRPO

    return [A2C, PPO, SAC, TD3, DDPG, TQC, TRPO]


@pytest.mark.parametrize("algo", _algorithms(), ids=lambda a: a.__name__)
def test_each_algorithm_learns_on_vec_normalize_with_eval_callback(algo, tmp_path) -> None:
    env = VecNormalize(make_vec_env(TINY, n_envs=2, seed=0))
    eval_env = VecNormalize(make_vec_env(TINY, n_envs=1, seed=1), training=False, norm_reward=False)
    small = {"policy_kwargs": {"net_arch": [16]}}
    if algo in (SAC, TD3, DDPG) or algo.__name__ == "TQC":
        small.update(learning_starts=50, batch_size=32, buffer_size=2000)
    else:
        small.update(n_steps=HORIZON // 2)
    model = algo("MlpPolicy", env, seed=0, **small)
    callback = EvalCallback(eval_env, eval_freq=HORIZON, n_eval_episodes=1, log_path=tmp_path)
    model.learn(2 * HORIZON, callback=callback)
    assert len(model.ep_info_buffer) >= 2  # episodes end within the run
    assert callback.evaluations_length == [[HORIZON]]  # one evaluation, a whole episode
