"""The geodesic shaping term of `mrcap/Transport-v0`: off by default, rewards a detour around a
pole, potential-based, and the same in the single env and the vector env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mrcap_env
from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.scenario.config import RewardWeights

SHAPED = {"reward": {"geodesic": 2.0}}


def _single(scenario: str, **overrides):
    return gym.make(mrcap_env.ENV_ID, scenario=scenario, action_mode="twist", **overrides).unwrapped


def test_off_by_default_and_reported_as_zero() -> None:
    assert RewardWeights().geodesic == 0.0
    env = _single("random")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
    assert info["reward_geodesic"] == 0.0
    assert env._rules.fields is None


def test_a_detour_around_a_pole_earns_the_shaped_progress() -> None:
    """A pole 1.5 m ahead on the line: sliding sideways moves away from the goal (negative
    progress) but along the way around the pole (positive geodesic term)."""
    reward_weights = {"progress": 0.0, "geodesic": 10.0}
    env = _single("open", obstacles=((1.5, 0.0, 0.2),), reward=reward_weights)
    env.reset(seed=0)
    sums = dict.fromkeys(("progress", "geodesic"), 0.0)
    reward = 0.0
    for _ in range(60):
        _, r, _, _, info = env.step(np.array([0.0, 1.0, 0.0], np.float32))
        reward += r
        for key in sums:
            sums[key] += info[f"reward_{key}"]
    assert env.state.payload_pose[1] > 0.9
    assert sums["progress"] < -0.05
    assert sums["geodesic"] > 0.3
    assert reward > 0


def test_the_term_is_potential_based() -> None:
    """Over an episode its terms sum to the start's geodesic distance minus the end's."""
    env = _single("random", time_limit=8.0, **SHAPED)
    env.reset(seed=3)
    start = env._rules.geodesic(env.state.batch())[0]
    rng = np.random.default_rng(0)
    total, done = 0.0, False
    while not done:
        action = np.array([1.0, 0.0, 0.0]) + rng.uniform(-0.5, 0.5, 3)
        _, _, terminated, truncated, info = env.step(action.astype(np.float32))
        total += info["reward_geodesic"]
        done = terminated or truncated
    end = env._rules.geodesic(env.state.batch())[0]
    assert abs(start - end) > 0.1
    assert total == pytest.approx(start - end, abs=1e-9)


@pytest.mark.parametrize("autoreset", ["next_step", "same_step"])
def test_each_team_matches_the_single_env(autoreset: str) -> None:
    """Three teams, 2 s episodes (restarts included), the term compared team by team; a vector
    env of one is the single env byte for byte."""
    overrides = {"time_limit": 2.0, **SHAPED}
    vec = TransportVectorEnv(3, "random", action_mode="twist", autoreset_mode=autoreset,
                             **overrides)  # fmt: skip
    singles = [_single("random", **overrides) for _ in range(3)]
    vec.reset(seed=11)
    for b, env in enumerate(singles):
        env.reset(seed=11 + b)
    rng = np.random.default_rng(2)
    pending = [False] * 3
    shaped = 0.0
    for _ in range(50):
        actions = rng.uniform(-1, 1, (3, 3)).astype(np.float32)
        _, v_reward, _, _, v_info = vec.step(actions)
        for b, env in enumerate(singles):
            if pending[b] and autoreset == "next_step":
                env.reset()
                reward, term, pending[b] = 0.0, 0.0, False
            else:
                _, reward, terminated, truncated, info = env.step(actions[b])
                term = info["reward_geodesic"]
                pending[b] = terminated or truncated
                if pending[b] and autoreset == "same_step":
                    env.reset()
                    pending[b] = False
            final = v_info.get("final_info", v_info) if autoreset == "same_step" else v_info
            source = final if autoreset == "same_step" and v_info.get("_final_info", [0] * 3)[b] \
                else v_info  # fmt: skip
            assert source["reward_geodesic"][b] == pytest.approx(term, abs=1e-9)
            assert v_reward[b] == pytest.approx(reward, abs=1e-5)
            shaped += abs(term)
    assert shaped > 0


def test_a_batch_of_one_is_the_single_env_byte_for_byte() -> None:
    """Wheel actions (the twist conversion is batched differently, equal to 1e-9)."""
    single = gym.make(mrcap_env.ENV_ID, scenario="random", time_limit=4.0, **SHAPED).unwrapped
    batch = TransportVectorEnv(1, "random", time_limit=4.0, **SHAPED)
    obs, _ = single.reset(seed=5)
    v_obs, _ = batch.reset(seed=5)
    assert v_obs[0].tobytes() == obs.tobytes()
    rng = np.random.default_rng(1)
    done = False
    while not done:
        action = rng.uniform(-0.2, 1.2, single.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = single.step(action)
        v_obs, v_reward, _, _, v_info = batch.step(action[None])
        assert v_obs[0].tobytes() == obs.tobytes()
        assert np.float64(reward).tobytes() == np.float64(v_reward[0]).tobytes()
        for key in (k for k in info if k.startswith("reward_")):
            assert np.float64(info[key]).tobytes() == v_info[key][:1].tobytes(), key
        done = terminated or truncated
