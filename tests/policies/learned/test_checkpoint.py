"""The safe checkpoint files give back the very policy and normalisation that were saved."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from mrcap_env.errors import UsageError
from policies.learned.checkpoint import (
    NETWORK,
    NORMALIZATION,
    Checkpoint,
    normalization_file,
    policy_files,
)
from policies.learned.manifest import MANIFEST, manifest_bytes
from policies.learned.networks import imitation_policy

VIEW = {"algo": "ppo", "action_mode": "twist", "frame": "path", "inputs": "all",
        "goal_scales": [0.05, 0.5], "obstacle_features": False}  # fmt: skip


def _write(folder, files: dict[str, bytes]):
    folder.mkdir(exist_ok=True)
    for name, data in files.items():
        (folder / name).write_bytes(data)
    (folder / MANIFEST).write_bytes(manifest_bytes(folder, list(files)))
    return Checkpoint(folder)


def _venv():
    return DummyVecEnv([lambda: gym.make("Pendulum-v1")])


def _policies():
    space = gym.spaces.Box(-np.inf, np.inf, (5,), np.float32)
    action = gym.spaces.Box(-1, 1, (2,), np.float32)
    yield "imitation", imitation_policy(space, action, net_arch=(8,), mean=np.arange(5.0),
                                        std=np.full(5, 2.0))  # fmt: skip
    yield "ppo", PPO("MlpPolicy", _venv(), policy_kwargs={"net_arch": [8]}, device="cpu").policy
    yield "sac", SAC("MlpPolicy", _venv(), policy_kwargs={"net_arch": [8]}, device="cpu").policy


@pytest.mark.parametrize(
    "name, policy", list(_policies()), ids=lambda v: v if isinstance(v, str) else ""
)
def test_a_policy_comes_back_bit_for_bit(name, policy, tmp_path) -> None:
    checkpoint = _write(tmp_path / name, policy_files(policy, VIEW))
    loaded = checkpoint.policy()
    assert type(loaded) is type(policy) and checkpoint.view() == VIEW
    saved, back = policy.state_dict(), loaded.state_dict()
    assert saved.keys() == back.keys() and all(torch.equal(saved[k], back[k]) for k in saved)
    obs = np.random.default_rng(0).normal(size=(4, *policy.observation_space.shape))
    obs = obs.astype(np.float32)
    expected = policy.predict(obs, deterministic=True)[0]
    assert np.array_equal(loaded.predict(obs, deterministic=True)[0], expected)


def test_normalisation_comes_back_and_normalises_as_vecnormalize(tmp_path) -> None:
    from training.learning.rl import restore_normalization

    venv = VecNormalize(_venv(), clip_obs=3.0, gamma=0.9)
    venv.reset()
    for _ in range(50):
        venv.step(np.random.default_rng(1).uniform(-2, 2, (1, 1)))
    checkpoint = _write(tmp_path / "n", {NORMALIZATION: normalization_file(venv)})
    obs = np.random.default_rng(2).normal(scale=3, size=(6, 3)).astype(np.float32)
    expected = venv.normalize_obs(obs)
    assert np.array_equal(checkpoint.normalizer().normalize_obs(obs), expected)
    again = restore_normalization(_venv(), checkpoint.normalization(), tmp_path / "n")
    assert np.array_equal(again.normalize_obs(obs), expected)
    assert again.ret_rms.count == venv.ret_rms.count and again.gamma == 0.9


def test_a_class_outside_the_tables_is_refused(tmp_path) -> None:
    policy = dict(_policies())["imitation"]
    files = policy_files(policy, VIEW)
    network = json.loads(files[NETWORK])
    network["arguments"]["activation_fn"] = {"class": "os.system"}
    files[NETWORK] = json.dumps(network).encode()
    with pytest.raises(UsageError, match="activation_fn 'os.system' is not one of"):
        _write(tmp_path / "x", files).policy()
