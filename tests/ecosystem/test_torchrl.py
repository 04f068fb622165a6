"""TorchRL's `GymEnv` and `PettingZooWrapper` on the registered ids, as TorchRL's docs use them."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs import GymEnv, PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import mrcap_env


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
