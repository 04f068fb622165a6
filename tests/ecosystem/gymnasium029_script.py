"""A script in Gymnasium 0.29's idioms, as CleanRL's scripts use them (written for these tests).

`python -m training.ecosystem.gymnasium029 tests/ecosystem/gymnasium029_script.py ENV_ID STEPS`
prints `global_step=..., episodic_return=...` for every episode that ends, as CleanRL does, and
checks each ended env's `final_observation` against its last observation space.
"""

import sys

import gymnasium as gym
import numpy as np


def make_env(env_id):
    def thunk():
        env = gym.make(env_id)
        env = gym.wrappers.FlattenObservation(env)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env = gym.wrappers.ClipAction(env)
        env = gym.wrappers.NormalizeObservation(env)
        env = gym.wrappers.TransformObservation(env, lambda obs: np.clip(obs, -10, 10))
        env = gym.wrappers.NormalizeReward(env, gamma=0.99)
        return gym.wrappers.TransformReward(env, lambda reward: np.clip(reward, -10, 10))

    return thunk


if __name__ == "__main__":
    env_id, steps = sys.argv[1], int(sys.argv[2])
    envs = gym.vector.SyncVectorEnv([make_env(env_id) for _ in range(2)])
    obs, _ = envs.reset(seed=0)
    envs.action_space.seed(0)
    for global_step in range(steps):
        obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
        if "final_info" in infos:
            for info in infos["final_info"]:
                if info and "episode" in info:
                    print(f"global_step={global_step}, episodic_return={info['episode']['r']}")
        for idx, trunc in enumerate(truncations):
            if trunc:
                assert infos["final_observation"][idx].shape == obs[idx].shape
                assert not np.array_equal(infos["final_observation"][idx], obs[idx])
    envs.close()
