"""SuperSuit's black death and vector-env conversion feeding SB3 PPO, as SuperSuit's docs do."""

from __future__ import annotations

import supersuit as ss
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

import mrcap_env


def test_black_death_vec_env_trains_sb3_ppo_across_failures_and_episode_ends(
    early_failure,
) -> None:
    env = mrcap_env.parallel_env(scenario="hw-failure", time_limit=3.0, **early_failure)
    env = ss.black_death_v3(env)  # steps once more with {} after the last agent left
    env = ss.pettingzoo_env_to_vec_env_v1(env)
    env = ss.concat_vec_envs_v1(env, 2, num_cpus=0, base_class="stable_baselines3")
    env = VecMonitor(env)
    assert env.num_envs == 8  # 2 copies x 4 robots
    # No `seed=`: SB3 would call `env.seed`, which SuperSuit's ConcatVecEnv lacks.
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, verbose=0)
    model.learn(total_timesteps=8 * 32 * 2)
    # 3 s episodes: 30 steps, then black death's one more step with {} that ends the episode
    # for every slot, the failed robot's too.
    assert len(model.ep_info_buffer) >= 8
    assert {int(info["l"]) for info in model.ep_info_buffer} == {31}
    env.close()
