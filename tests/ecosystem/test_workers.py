"""Every env and vector env built inside a worker process, as the tools that run workers do:
Gymnasium's `AsyncVectorEnv`, SB3's `SubprocVecEnv`, TorchRL's `ParallelEnv` and Ray.

Spawned workers have not imported `mrcap_env`: an id reaches them in Gymnasium's
`"mrcap_env:<id>"` form, or through a maker that imports the package (a pickled function of
it, `mrcap_env.parallel_env`, a lambda over either).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mrcap_env

TINY = "mrcap/Transport-tiny-v0"
IMPORTING = f"mrcap_env:{TINY}"
HORIZON = mrcap_env.ENV_IDS[TINY]["max_episode_steps"]


def _run_past_an_episode(env) -> None:
    """Step a Gymnasium vector env past the end of the first episode."""
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    zeros = np.zeros(env.action_space.shape, dtype=np.float32)
    ended = 0
    for _ in range(HORIZON + 1):
        obs, reward, terminated, truncated, info = env.step(zeros)
        ended += int(np.sum(terminated | truncated))
        assert np.isfinite(reward).all() and "reward_progress" in info
    assert ended == env.num_envs
    env.close()


@pytest.mark.parametrize("context", ["spawn", "forkserver", "fork"])
def test_gymnasium_async_vector_env_in_every_start_method(context: str) -> None:
    env = gym.vector.AsyncVectorEnv([lambda: gym.make(IMPORTING)] * 2, context=context)
    _run_past_an_episode(env)


def test_gymnasium_make_vec_async_of_an_id() -> None:
    _run_past_an_episode(gym.make_vec(IMPORTING, num_envs=2, vectorization_mode="async"))


def test_sb3_subproc_vec_env_learns_with_every_start_method() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    for method in ("spawn", "forkserver"):
        env = make_vec_env(IMPORTING, n_envs=2, vec_env_cls=SubprocVecEnv,
                           vec_env_kwargs={"start_method": method})  # fmt: skip
        model = PPO("MlpPolicy", env, n_steps=HORIZON, batch_size=100, n_epochs=1, seed=0)
        model.learn(2 * HORIZON)
        assert len(model.ep_info_buffer) == 2  # one episode per env, from SB3's Monitor
        assert {int(info["l"]) for info in model.ep_info_buffer} == {HORIZON}
        env.close()


def _gym_env():
    from torchrl.envs import GymEnv

    return GymEnv(IMPORTING)


def _native_vector_env():
    from torchrl.envs import GymWrapper

    return GymWrapper(gym.make_vec(IMPORTING, num_envs=3, autoreset_mode="same_step"))


def _agents():
    from torchrl.envs import PettingZooWrapper

    return PettingZooWrapper(mrcap_env.parallel_env(scenario="tiny"), use_mask=True,
                             done_on_any=False, categorical_actions=False)  # fmt: skip


@pytest.mark.parametrize(
    ("maker", "batch"), [(_gym_env, ()), (_native_vector_env, (3,)), (_agents, ())]
)
def test_torchrl_parallel_env_of_each_env(maker, batch: tuple[int, ...]) -> None:
    from torchrl.envs import ParallelEnv
    from torchrl.envs.utils import check_env_specs

    env = ParallelEnv(2, maker, mp_start_method="spawn")
    try:
        check_env_specs(env, seed=0)
        assert env.batch_size == (2, *batch)
        rollout = env.rollout(HORIZON + 2, break_when_any_done=False)
        assert rollout.batch_size == (2, *batch, HORIZON + 2)
    finally:
        env.close()


def test_ray_workers_build_the_env_and_the_native_vector_env() -> None:
    ray = pytest.importorskip("ray")

    def episode(env_id: str) -> tuple[int, int]:
        """In a Ray worker: one zero-action episode of `env_id`, then its native vector env."""
        env = gym.make(env_id)
        env.reset(seed=0)
        steps, done = 0, False
        while not done:
            *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            steps, done = steps + 1, terminated or truncated
        vec = gym.make_vec(env_id, num_envs=2)
        vec.reset(seed=0)
        return steps, vec.num_envs

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, configure_logging=False,
             _node_ip_address="127.0.0.1")  # fmt: skip
    try:
        assert ray.get(ray.remote(episode).remote(IMPORTING)) == (HORIZON, 2)
        agents = ray.remote(lambda: mrcap_env.parallel_env(scenario="tiny").possible_agents)
        assert ray.get(agents.remote()) == ["robot_0", "robot_1"]
    finally:
        ray.shutdown()
