"""The native vector env: Gymnasium conventions and team-by-team parity with the single env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv

import mrcap_env
from mrcap_env.envs.transport import ACTION_MODES, REWARD_TERMS, TransportEnv
from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.scenario.config import Disturbance, RobotFailure
from mrcap_env.scenario.presets import make_scenario

ATOL = 1e-5
"""Float32 observations and rewards of team b against the single env (positions ~1e1 m)."""


def make_vec(num_envs: int = 3, **kwargs) -> VectorEnv:
    return gym.make_vec(
        mrcap_env.ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
    )


def test_make_vec_returns_the_native_vector_env() -> None:
    env = make_vec(4, scenario="open")
    assert isinstance(env.unwrapped, TransportVectorEnv)
    assert env.observation_space.shape == (4, *env.single_observation_space.shape)
    assert env.action_space.shape == (4, *env.single_action_space.shape)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert info["time"].shape == (4,) and info["_time"].all()
    assert {f"reward_{k}" for k in REWARD_TERMS} <= set(info)
    assert all(isinstance(value, np.ndarray) and len(value) == 4 for value in info.values())


def _singles(name, mode, seeds, **overrides):
    envs = [gym.make(mrcap_env.ENV_ID, scenario=name, action_mode=mode, **overrides) for _ in seeds]
    return envs, [env.reset(seed=s) for env, s in zip(envs, seeds, strict=True)]


def _compare(b, single, batch, step) -> None:
    obs, reward, terminated, truncated, info = single
    v_obs, v_reward, v_term, v_trunc, v_info = batch
    np.testing.assert_allclose(v_obs[b], obs, rtol=0, atol=ATOL, err_msg=f"obs, step {step}")
    assert v_reward[b] == pytest.approx(reward, abs=ATOL), step
    assert (v_term[b], v_trunc[b]) == (terminated, truncated), step
    for key in ("is_success", "contact", "clipped"):
        assert v_info[key][b] == info[key], (key, step)
    assert np.array_equal(v_info["alive"][b], info["alive"])
    for key in ("time", "distance_to_goal", "max_joint_force", "max_lateral_slip"):
        assert v_info[key][b] == pytest.approx(info[key], abs=1e-6), (key, step)
    for key in REWARD_TERMS:
        value = info[f"reward_{key}"]
        assert v_info[f"reward_{key}"][b] == pytest.approx(value, abs=1e-6), (key, step)


@pytest.mark.parametrize(
    ("name", "mode", "traction"),
    [(name, mode, "coulomb") for name in ("hw-failure", "random") for mode in ACTION_MODES]
    + [("hw-failure", "twist", "slip")],
)
def test_each_team_matches_the_single_env_with_that_seed(
    name: str, mode: str, traction: str
) -> None:
    """300 steps; hw-failure's failure moved to 10 s; team 1 restarts after 30 steps."""
    overrides = {"time_limit": 3.0} if name == "random" else {}
    overrides["traction"] = traction
    sc = make_scenario(name)
    if sc.events:
        import dataclasses

        overrides["events"] = tuple(dataclasses.replace(e, time=10.0) for e in sc.events)
    seeds = [5, 6, 7]
    env = make_vec(3, scenario=name, action_mode=mode, **overrides)
    singles, starts = _singles(name, mode, seeds, **overrides)
    v_obs, _ = env.reset(seed=seeds[0])
    for b, (obs, _) in enumerate(starts):
        np.testing.assert_allclose(v_obs[b], obs, atol=ATOL)
    rng = np.random.default_rng(3)
    pending = [False] * 3
    for step in range(300):
        actions = rng.uniform(-0.2, 1.2, env.action_space.shape).astype(np.float32)
        batch = env.step(actions)
        for b, single in enumerate(singles):
            if pending[b]:
                obs, info = single.reset()
                out = (obs, 0.0, False, False, info)
                pending[b] = False
            else:
                out = single.step(actions[b])
                pending[b] = out[2] or out[3]
            _compare(b, out, batch, step)
    assert not batch[4]["alive"].all() or name == "random"


def test_seeding_from_one_seed_or_a_list() -> None:
    env = make_vec(3, scenario="random")
    first, _ = env.reset(seed=10)
    listed, _ = env.reset(seed=[10, 11, 12])
    assert np.array_equal(first, listed)
    assert not np.array_equal(first[0], first[1])
    with pytest.raises(ValueError, match="one per team"):
        env.reset(seed=[1, 2])


def test_same_step_autoreset_returns_final_observations() -> None:
    env = make_vec(2, scenario="open", time_limit=0.5, autoreset_mode="same_step")
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    for _ in range(4):
        obs, _, terminated, truncated, info = env.step(action)
        assert "final_obs" not in info
    obs, _, terminated, truncated, info = env.step(action)
    assert truncated.all() and not terminated.any()
    assert info["_final_obs"].all()
    time_left = env.unwrapped.layout.get(obs, "time_left")
    assert np.all(time_left == 1.0)
    assert np.all(env.unwrapped.layout.get(info["final_obs"], "time_left") < 0.01)


def test_next_step_autoreset_restarts_the_ended_team() -> None:
    env = make_vec(2, scenario="open", per_team={"time_limit": [0.5, 10.0]})
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    for _ in range(5):
        _, _, _, truncated, _ = env.step(action)
    assert truncated.tolist() == [True, False]
    obs, reward, terminated, truncated, info = env.step(action)
    assert info["time"].tolist() == pytest.approx([0.0, 0.6])
    assert reward[0] == 0.0 and not (terminated[0] or truncated[0])


@pytest.mark.parametrize(
    ("mode", "team_0", "team_1"),
    [("same_step", [2, 5], [4, 7]), ("next_step", [2, 6], [4])],
)
def test_max_episode_steps_truncates_each_team_as_time_limit_would(
    mode: str, team_0: list[int], team_1: list[int]
) -> None:
    """3 steps per episode; team 1 is reset before step 2. Next-step autoreset spends one
    step on the reset, which does not count."""
    env = TransportVectorEnv(2, "open", max_episode_steps=3, autoreset_mode=mode)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    ends: list[list[bool]] = []
    for step in range(8):
        if step == 2:
            env.reset(options={"reset_mask": [False, True]})
        _, _, terminated, truncated, _ = env.step(action)
        assert not terminated.any()
        ends.append(truncated.tolist())
    assert [i for i, e in enumerate(ends) if e[0]] == team_0
    assert [i for i, e in enumerate(ends) if e[1]] == team_1


@pytest.mark.parametrize("value", [0, 2.5, True])
def test_invalid_max_episode_steps_raise(value) -> None:
    with pytest.raises(ValueError, match="max_episode_steps"):
        TransportVectorEnv(1, "open", max_episode_steps=value)


def test_render_draws_the_chosen_team() -> None:
    env = make_vec(2, scenario="hw-obstacles", render_mode="rgb_array", render_team=1)
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


@pytest.mark.parametrize("value", [0, -1, 2.5])
def test_invalid_num_envs_raise(value) -> None:
    with pytest.raises(ValueError, match="num_envs"):
        make_vec(value, scenario="open")


def test_per_team_overrides_of_the_wrong_length_raise() -> None:
    with pytest.raises(ValueError, match=r"per_team\['friction'\] has 2 values.*\(3\)"):
        make_vec(3, scenario="open", per_team={"friction": [0.5, 0.6]})
    with pytest.raises(ValueError, match="team 1"):
        make_vec(2, scenario="open", per_team={"friction": [0.5, -1.0]})


def test_bad_actions_name_the_team() -> None:
    env = make_vec(3, scenario="open")
    env.reset(seed=0)
    actions = np.zeros(env.action_space.shape, dtype=np.float32)
    actions[1, 3] = np.inf
    with pytest.raises(ValueError, match=r"team 1 .*index \(3,\)"):
        env.step(actions)
    with pytest.raises(ValueError, match="shape"):
        env.step(actions[:2])


def test_step_before_reset_raises() -> None:
    env = TransportVectorEnv(2, scenario="open")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(env.action_space.shape))


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_step_follows_the_vector_env_conventions(mode: str) -> None:
    """Batched spaces and dtypes, a `_key` mask beside every info key, float32 observations."""
    env = make_vec(3, scenario="random", action_mode=mode)
    env.reset(seed=4)
    env.action_space.seed(0)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs.dtype == np.float32 and obs in env.observation_space
        assert reward.shape == (3,) and reward.dtype == np.float64
        assert terminated.dtype == bool and truncated.dtype == bool
        for key, value in info.items():
            if key.startswith("_"):
                continue
            assert info[f"_{key}"].shape == (3,) and info[f"_{key}"].dtype == bool, key
            if isinstance(value, np.ndarray):
                assert value.shape[0] == 3, key


def test_same_seed_and_actions_are_bitwise_identical() -> None:
    runs = []
    for _ in range(2):
        env = make_vec(2, scenario="random", action_mode="twist")
        obs, _ = env.reset(seed=7)
        trace = [obs]
        for _ in range(20):
            trace.append(env.step(np.full(env.action_space.shape, 0.4, np.float32))[0])
        runs.append(np.stack(trace))
    assert np.array_equal(runs[0], runs[1])


def test_twist_wheels_match_the_single_env_conversion() -> None:
    """The batch-wide twist conversion gives each team the single env's wheel commands."""
    vec = TransportVectorEnv(3, "random", action_mode="twist")
    vec.reset(seed=2)
    actions = np.array([[0.5, -0.2, 0.3], [-0.7, 0.1, -0.9], [0.0, 0.0, 1.0]])
    batch = vec.wheel_commands(actions)
    for b in range(3):
        single = gym.make(mrcap_env.ENV_ID, scenario="random", action_mode="twist").unwrapped
        single.reset(seed=2 + b)
        np.testing.assert_array_equal(batch[b], single.wheel_commands(actions[b]))


def test_gymnasium_episode_statistics_wrapper_counts_each_team() -> None:
    """Gymnasium's own vector wrapper reads the declared autoreset mode and the masks."""
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    env = RecordEpisodeStatistics(make_vec(2, scenario="open", per_team={"time_limit": [0.5, 1]}))
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    lengths = {}
    for _ in range(12):
        *_, info = env.step(action)
        if "episode" in info:
            for b in np.flatnonzero(info["_episode"]):
                lengths.setdefault(int(b), int(info["episode"]["l"][b]))
    assert lengths == {0: 5, 1: 10}


def _same_bytes(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.astype(b.dtype).tobytes() == b.tobytes()


@pytest.mark.parametrize(
    ("name", "traction"),
    [("hw-failure", "coulomb"), ("hw-disturbance", "coulomb"), ("hw-disturbance", "slip")],
)
def test_a_batch_of_one_is_the_single_env_byte_for_byte(name: str, traction: str) -> None:
    """A whole episode (events moved to 2 s, time limit 6 s) with the same actions."""
    import dataclasses

    sc = make_scenario(name, traction=traction, time_limit=6.0)
    sc = dataclasses.replace(sc, events=tuple(dataclasses.replace(e, time=2.0) for e in sc.events))
    single, batch = gym.make(mrcap_env.ENV_ID, scenario=sc).unwrapped, TransportVectorEnv(1, sc)
    obs, info = single.reset(seed=4)
    v_obs, v_info = batch.reset(seed=4)
    assert v_obs[0].tobytes() == obs.tobytes()
    rng = np.random.default_rng(0)
    done = False
    while not done:
        action = rng.uniform(-0.2, 1.2, single.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = single.step(action)
        v_obs, v_reward, v_term, v_trunc, v_info = batch.step(action[None])
        assert v_obs[0].tobytes() == obs.tobytes()
        assert (v_reward[0], v_term[0], v_trunc[0]) == (reward, terminated, truncated)
        assert _same_bytes(reward, v_reward[0])
        assert set(v_info) == set(info) | {f"_{key}" for key in info}
        for key, value in info.items():
            assert _same_bytes(value, v_info[key][0]), key
        done = terminated or truncated
    assert truncated and single.state.time >= 6.0 - 1e-9
    if name == "hw-failure":
        assert not info["alive"].all()


EPISODE_EVENTS = (
    Disturbance(time=4.0, dx=0.1, dy=-0.05, impulse=(2.0, -1.0)),
    RobotFailure(time=8.0, robot=1, mode="detach"),
    RobotFailure(time=12.0, robot=0, mode="unpowered"),
)
"""A shift with an impulse, a middle robot detached and one unpowered, within 20 s."""


@pytest.mark.parametrize(
    ("name", "mode", "overrides"),
    [("random-failure", mode, {}) for mode in ACTION_MODES]
    + [("hw-disturbance", mode, {"traction": "slip", "noise": "gazebo"}) for mode in ACTION_MODES],
)
def test_a_batch_of_one_is_the_single_env_bit_for_bit_through_events(
    name: str, mode: str, overrides: dict
) -> None:
    """A whole 20 s episode (200 steps) with a disturbance, a detach and an unpowered robot,
    in both action modes (with slip tyres, sensor and actuator noise in the second pair):
    every observation, reward, termination, truncation and info value equal to the last bit,
    since both envs run the same world, action, observation and rule code."""
    sc = make_scenario(name, time_limit=20.0, events=EPISODE_EVENTS, **overrides)
    single = TransportEnv(sc, action_mode=mode)
    batch = TransportVectorEnv(1, sc, action_mode=mode, autoreset_mode="disabled")
    obs, info = single.reset(seed=11)
    v_obs, v_info = batch.reset(seed=11)
    rng = np.random.default_rng(5)
    steps, done = 0, False
    while True:
        assert np.array_equal(v_obs[0], obs), f"obs, step {steps}"
        assert set(v_info) == set(info) | {f"_{key}" for key in info}
        for key, value in info.items():
            assert _same_bytes(value, v_info[key][0]), (key, steps)
        if done:
            break
        action = rng.uniform(-1.2, 1.2, single.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = single.step(action)
        v_obs, v_reward, v_term, v_trunc, v_info = batch.step(action[None])
        assert _same_bytes(reward, v_reward[0]), steps
        assert (bool(v_term[0]), bool(v_trunc[0])) == (terminated, truncated), steps
        steps, done = steps + 1, terminated or truncated
    assert truncated and steps == 200
    assert info["alive"].tolist() == [False, False, True, True]
    assert np.isnan(single.state.robot_poses[1]).all()


def _assert_same_tree(a, b, where: str) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            _assert_same_tree(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, tuple):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same_tree(x, y, f"{where}/{i}")
    else:
        assert _same_bytes(a, b), where


def test_a_sharded_world_changes_no_bit(monkeypatch) -> None:
    """Four teams, one per Pymunk space, against four in one space: a run of 2 s episodes
    with autoresets (obstacles, random layouts) gives the same observations, rewards and
    infos to the last bit."""
    import mrcap_env.world.batch as batch_module

    envs = [TransportVectorEnv(4, "random", time_limit=2.0)]
    monkeypatch.setattr(batch_module, "ROBOTS_PER_SPACE", 1)
    envs.append(TransportVectorEnv(4, "random", time_limit=2.0))
    assert [len(env.world.spaces) for env in envs] == [1, 4]
    one, sharded = (env.reset(seed=3) for env in envs)
    _assert_same_tree(one, sharded, "reset")
    rng = np.random.default_rng(2)
    ended = 0
    for step in range(50):
        actions = rng.uniform(-0.2, 1.2, envs[0].action_space.shape).astype(np.float32)
        one, sharded = (env.step(actions) for env in envs)
        _assert_same_tree(one, sharded, f"step {step}")
        ended += int(one[2].sum() + one[3].sum())
    assert ended > 0
