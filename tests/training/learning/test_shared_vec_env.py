"""The parameter-sharing VecEnv: SB3-style sanity checks, episode ends, dead robots, PPO."""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import (
    _check_box_obs,
    _check_obs,
    _check_unsupported_spaces,
)
from stable_baselines3.common.utils import check_for_correct_spaces
from stable_baselines3.common.vec_env import VecCheckNan

from mrcap_env import RobotFailure
from training.learning.shared_vec_env import (
    SharedBatchVecEnv,
    SharedPolicyVecEnv,
    make_shared_vec_env,
)

TINY = {"scenario": "open", "n_robots": 2}
"""Two robots, no obstacles: the tiny scenario for fast checks."""


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    # A 64-unit MLP is far faster on one thread than on contended cores.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def random_actions(vec: SharedPolicyVecEnv, rng: np.random.Generator) -> np.ndarray:
    space = vec.action_space
    return rng.uniform(space.low, space.high, (vec.num_envs, *space.shape)).astype(space.dtype)


def wheel_commands_after_one_step(action: np.ndarray, vec: SharedPolicyVecEnv) -> np.ndarray:
    """The rate-limited wheel commands [rad/s] a robot at rest holds after one env step."""
    robot = vec.envs[0].scenario.robot
    target = np.clip(action, -1.0, 1.0) * robot.max_wheel_speed
    step = robot.max_wheel_accel * vec.envs[0].scenario.dt
    command = np.zeros(2)
    for _ in range(vec.envs[0].scenario.substeps):
        command += np.clip(target - command, -step, step)
    return command


def test_sb3_sanity_checks() -> None:
    vec = make_shared_vec_env(n_envs=3, **TINY)
    n_robots = TINY["n_robots"]
    assert vec.num_envs == 3 * n_robots
    par = vec.envs[0]
    check_for_correct_spaces(vec, par.observation_space("robot_0"), par.action_space("robot_0"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check_unsupported_spaces(vec, vec.observation_space, vec.action_space)
        _check_box_obs(vec.observation_space)
    vec.seed(0)
    obs = vec.reset()
    assert obs.shape == (vec.num_envs, *vec.observation_space.shape) and obs.dtype == np.float32
    for row in obs:
        _check_obs(row, vec.observation_space, "reset")
    checked = VecCheckNan(vec, raise_exception=True)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, rewards, dones, infos = checked.step(random_actions(vec, rng))
        assert rewards.shape == dones.shape == (vec.num_envs,)
        assert rewards.dtype == np.float32 and dones.dtype == bool
        assert isinstance(infos, list) and len(infos) == vec.num_envs
        for row in obs:
            _check_obs(row, vec.observation_space, "step")
    assert vec.get_attr("scenario")[0] is par.scenario
    assert len(vec.env_method("state")) == vec.num_envs
    assert vec.env_is_wrapped(object) == [False] * vec.num_envs


def test_seeded_reset_is_reproducible() -> None:
    runs = []
    for _ in range(2):
        vec = make_shared_vec_env(n_envs=2, scenario="hw-obstacles")
        vec.seed(5)
        obs = [vec.reset()]
        rng = np.random.default_rng(1)
        obs += [vec.step(random_actions(vec, rng))[0] for _ in range(5)]
        runs.append(np.array(obs))
    np.testing.assert_array_equal(runs[0], runs[1])
    # Copies get different seeds (the start is jittered), so different starts.
    m = len(vec.agents)
    assert not np.array_equal(runs[0][0, :m], runs[0][0, m:])


def test_time_limit_ends_every_slot_with_terminal_observation() -> None:
    vec = make_shared_vec_env(n_envs=2, time_limit=0.5, **TINY)
    vec.reset()
    steps = round(0.5 / vec.envs[0].scenario.control_period)
    for _ in range(steps - 1):
        assert not vec.step(np.zeros((vec.num_envs, 2)))[2].any()
    obs, _, dones, infos = vec.step(np.zeros((vec.num_envs, 2)))
    assert dones.all()
    layout = vec.envs[0].local_layout
    for k, info in enumerate(infos):
        assert info["TimeLimit.truncated"] and info["episode"]["l"] == steps
        assert layout.get(info["terminal_observation"], "time_left") == pytest.approx(0.0)
        assert layout.get(obs[k], "time_left") == 1.0  # the copy was reset


def test_failed_robot_idles_until_its_team_finishes() -> None:
    failure = RobotFailure(time=0.2, robot=1, mode="detach")
    vec = make_shared_vec_env(n_envs=2, time_limit=1.0, events=(failure,), **TINY)
    vec.reset()
    layout = vec.envs[0].local_layout
    slot = 1  # copy 0, robot 1
    steps = round(1.0 / vec.envs[0].scenario.control_period)
    history = [vec.step(np.full((vec.num_envs, 2), 0.5)) for _ in range(steps)]
    dones = np.array([h[2] for h in history])
    fail = round(failure.time / vec.envs[0].scenario.control_period)
    obs, rewards, _, infos = history[fail]
    assert dones[fail, slot] and not dones[fail, 0]
    assert not infos[slot]["TimeLimit.truncated"] and infos[slot]["episode"]["l"] == fail + 1
    assert layout.get(infos[slot]["terminal_observation"], "alive") == 0.0
    for obs, rewards, done, infos in history[fail + 1 : -1]:
        assert not done[slot] and rewards[slot] == 0.0 and infos[slot] == {"idle": True}
        assert not obs[slot].any() and rewards[0] != 0.0
    obs, _, done, infos = history[-1]
    assert done.all() and not infos[slot]["TimeLimit.truncated"]
    assert "episode" not in infos[slot]  # idling is not an episode of the robot
    assert layout.get(obs[slot], "alive") == 1.0  # back in the new episode
    assert dones[:, slot].sum() == 2 and dones[:, 0].sum() == 1


def test_ppo_trains_one_policy_for_every_robot(one_torch_thread: None) -> None:
    vec = make_shared_vec_env(n_envs=2, time_limit=5.0, **TINY)
    n_steps = 256
    model = PPO("MlpPolicy", vec, n_steps=n_steps, batch_size=256, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=3 * n_steps * vec.num_envs)
    assert model.num_timesteps == 3 * n_steps * vec.num_envs
    buffer = model.rollout_buffer  # one buffer, one policy, every robot's transitions
    assert (buffer.buffer_size, buffer.n_envs) == (n_steps, vec.num_envs)
    assert len(model.ep_info_buffer) > 0
    # The one policy's action for slot c * m + j is what robot j of copy c drives with.
    obs = vec.reset()
    actions, _ = model.predict(obs, deterministic=True)
    vec.step(actions)
    m = len(vec.agents)
    for k, action in enumerate(actions):
        commands = vec.envs[k // m].world_state.robot_commands[k % m]
        np.testing.assert_allclose(commands, wheel_commands_after_one_step(action, vec))
    assert len({tuple(a) for a in np.round(actions, 6)}) > 1


@pytest.mark.parametrize("mode", ["detach", "unpowered"])
def test_batched_slots_match_the_per_copy_vec_env(mode: str) -> None:
    """The batched world's slots give `SharedPolicyVecEnv`'s observations, rewards, dones and
    episode records, through a failed robot's idling and the restart of every team."""
    failure = RobotFailure(time=0.3, robot=1, mode=mode)
    kwargs = {"scenario": "random", "time_limit": 1.2, "events": (failure,)}
    copies = make_shared_vec_env(n_envs=3, **kwargs)
    batched = SharedBatchVecEnv(teams=3, **kwargs)
    assert batched.num_envs == copies.num_envs
    assert batched.observation_space == copies.observation_space
    for vec in (copies, batched):
        vec.seed(11)
    obs, b_obs = copies.reset(), batched.reset()
    np.testing.assert_allclose(b_obs, obs, atol=1e-5)
    rng = np.random.default_rng(3)
    steps = round(1.2 / copies.envs[0].scenario.control_period)
    idle = episodes = 0
    for t in range(2 * steps + 3):
        actions = random_actions(copies, rng)
        obs, rewards, dones, infos = copies.step(actions)
        b_obs, b_rewards, b_dones, b_infos = batched.step(actions)
        np.testing.assert_allclose(b_obs, obs, atol=1e-5, err_msg=f"step {t}")
        np.testing.assert_allclose(b_rewards, rewards, atol=1e-5, err_msg=f"step {t}")
        assert np.array_equal(b_dones, dones), t
        idle += sum("idle" in info for info in b_infos)
        episodes += sum("episode" in info for info in b_infos)
        for k, (info, b_info) in enumerate(zip(infos, b_infos, strict=True)):
            for key in ("idle", "is_success", "TimeLimit.truncated"):
                assert b_info.get(key) == info.get(key), (t, k, key)
            assert ("episode" in b_info) == ("episode" in info), (t, k)
            if "episode" in info:
                assert b_info["episode"]["l"] == info["episode"]["l"]
                assert b_info["episode"]["r"] == pytest.approx(info["episode"]["r"], abs=1e-4)
            if "terminal_observation" in info:
                np.testing.assert_allclose(
                    b_info["terminal_observation"], info["terminal_observation"], atol=1e-5
                )
    assert idle > 0 and episodes == 2 * batched.num_envs
