"""TorchRL's `GymEnv`, `GymWrapper` and `PettingZooWrapper` on the registered ids, single and
vectorised, as TorchRL's docs use them."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from torchrl.envs import GymEnv, GymWrapper, PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import mrcap_env
from mrcap_env.envs.vector import TransportVectorEnv


@pytest.mark.parametrize("env_id", ["mrcap/Transport-open-v0", "mrcap/Transport-hw-failure-v0"])
def test_gym_env_specs_and_rollout(env_id: str) -> None:
    env = GymEnv(env_id)  # TorchRL probes `frameskip`, expecting a TypeError
    check_env_specs(env, seed=0)
    env.set_seed(0)
    rollout = env.rollout(50)
    assert rollout["next", "observation"].shape == (50, *env.observation_spec["observation"].shape)
    assert torch.isfinite(rollout["next", "reward"]).all()


@pytest.mark.parametrize("name", ["open", "hw-failure"])
def test_pettingzoo_wrapper_specs_and_rollout_past_a_failure(name: str, early_failure) -> None:
    overrides = early_failure if name == "hw-failure" else {}
    env = PettingZooWrapper(
        mrcap_env.parallel_env(scenario=name, **overrides),
        use_mask=True,
        done_on_any=False,  # sends actions for every agent, those that left too
        categorical_actions=False,
    )
    check_env_specs(env, seed=0)
    rollout = env.rollout(30, break_when_any_done=False)
    group = next(iter(env.group_map))
    assert rollout["next", group, "reward"].shape[:2] == (30, 4)
    info = rollout["next", group, "info"]
    assert {"reward_progress", "is_success", "alive"} <= set(info.keys())
    mask = rollout["next", group, "mask"]
    if name == "hw-failure":  # robot 3 left after 1 s, the others carried on
        assert not mask[-1, 3] and mask[-1, :3].all()
        assert not np.asarray(info["alive"][-1, 0])[3]
    else:
        assert mask.all()


TINY = "mrcap/Transport-tiny-v0"
TINY_STEPS = mrcap_env.ENV_IDS[TINY]["max_episode_steps"]


def _check_vector_rollout(env, num_envs: int) -> None:
    """Specs hold, and a rollout past one episode sees every env end and restart."""
    check_env_specs(env, seed=0)
    assert env.batch_size == (num_envs,)
    rollout = env.rollout(TINY_STEPS + 5, break_when_any_done=False)
    done = rollout["next", "done"].squeeze(-1)
    assert done.shape == (num_envs, TINY_STEPS + 5)
    assert done[:, TINY_STEPS - 1].all() and done.sum() == num_envs
    time_left = env.observation_spec["observation"].shape[-1] - 1  # the last entry
    after = rollout["next", "observation"][:, TINY_STEPS, time_left]
    assert torch.all(after > 0.9)  # the second episode has begun


def test_gym_env_with_num_envs_runs_gymnasiums_async_vector_env() -> None:
    """TorchRL builds an AsyncVectorEnv of the single env, its workers spawned: the
    `mrcap_env:` prefix has Gymnasium import the package there (a script that imports
    `mrcap_env` at the top needs no prefix: spawned workers import the main module)."""
    env = GymEnv(f"mrcap_env:{TINY}", num_envs=2)
    _check_vector_rollout(env, 2)
    rollout = env.rollout(3)
    assert {"reward_progress", "is_success", "alive"} <= set(rollout["next"].keys())
    assert rollout["next", "alive"].shape == (2, 3, 2)
    env.close()


@pytest.mark.parametrize("vectorization_mode", ["sync", "async", "vector_entry_point"])
def test_gym_wrapper_of_every_vector_env_of_an_id(vectorization_mode: str) -> None:
    """Gymnasium's sync/async vector envs and the native one (every id has it), in the
    autoreset mode TorchRL's `GymWrapper` takes with infos: same-step."""
    same_step = gym.vector.AutoresetMode.SAME_STEP
    if vectorization_mode == "vector_entry_point":
        vec = gym.make_vec(TINY, num_envs=3, autoreset_mode=same_step)
        assert isinstance(vec.unwrapped, TransportVectorEnv)
    else:
        vec = gym.make_vec(TINY, 3, vectorization_mode, vector_kwargs={"autoreset_mode": same_step})
    env = GymWrapper(vec)
    _check_vector_rollout(env, 3)
    assert torch.isfinite(env.rollout(3)["next", "reward_effort"]).all()
    env.close()


def test_gym_wrapper_of_the_native_vector_env_without_autoreset() -> None:
    """TorchRL's preferred mode: it resets ended teams itself (`reset_mask`)."""
    vec = gym.make_vec(TINY, num_envs=2, autoreset_mode="disabled")
    _check_vector_rollout(GymWrapper(vec), 2)
