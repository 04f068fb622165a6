"""What tools that only see ids, kwargs, specs and infos rely on."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import json
import multiprocessing
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils.env_checker import check_env

import mrcap_env
import mrcap_env.envs.parallel
from mrcap_env import (
    DEFAULT_MAX_EPISODE_STEPS,
    ENV_ID,
    ENV_IDS,
    PRESETS,
    SHORT_TIME_LIMITS,
    TRAINING_TIME_LIMITS,
    make_scenario,
)
from mrcap_env.envs.rules import REWARD_TERMS
from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.errors import UsageError
from mrcap_env.protocol import tier_of
from mrcap_env.scenario.files import ScenarioFileError, scenario_to_dict


def test_unknown_kwarg_is_a_type_error_worded_as_pythons_and_a_value_error() -> None:
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'") as caught:
        gym.make("mrcap/Transport-open-v0", frameskip=4)
    assert isinstance(caught.value, ValueError) and isinstance(caught.value, UsageError)
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'n_robot'.*'n_robots'"):
        mrcap_env.parallel_env(scenario="open", n_robot=3)


def _expected_time_limit(env_id: str, name: str) -> float:
    short = env_id.removeprefix("mrcap/Transport-").removesuffix("-v0").removesuffix("-twist")
    if short.endswith("-short"):
        return SHORT_TIME_LIMITS[short.removesuffix("-short")]
    tier = tier_of(name)
    return PRESETS[name].time_limit if tier is None else TRAINING_TIME_LIMITS[tier]


def test_registered_ids_have_finite_horizons_and_are_listed() -> None:
    assert set(PRESETS) <= {a["kwargs"]["scenario"] for a in ENV_IDS.values()}
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        gym.pprint_registry()
    for env_id, args in ENV_IDS.items():
        assert env_id in text.getvalue()
        env = gym.make(env_id)
        scenario = env.unwrapped.scenario
        steps = env.spec.max_episode_steps
        assert steps == args["max_episode_steps"] and 0 < steps < 10_000
        assert steps == round(scenario.time_limit / scenario.control_period)
        name = args["kwargs"]["scenario"]
        assert scenario.time_limit == _expected_time_limit(env_id, name), env_id
        assert env.unwrapped.action_mode == ("twist" if "-twist-" in env_id else "wheels")
    assert ENV_IDS["mrcap/Transport-open-twist-v0"]["kwargs"]["action_mode"] == "twist"
    assert ENV_IDS["mrcap/Transport-tiny-twist-v0"]["max_episode_steps"] == 200
    assert ENV_IDS["mrcap/Transport-open-short-v0"]["max_episode_steps"] == 300


def test_any_scenario_id_has_the_longest_presets_horizon() -> None:
    assert gym.spec(ENV_ID).max_episode_steps == DEFAULT_MAX_EPISODE_STEPS == 9000
    longest = max(round(s.time_limit / s.control_period) for s in PRESETS.values())
    assert DEFAULT_MAX_EPISODE_STEPS == longest
    assert gym.make(ENV_ID, scenario="tiny").spec.max_episode_steps == 9000
    assert gym.make(ENV_ID, scenario="tiny", max_episode_steps=50).spec.max_episode_steps == 50


@pytest.mark.parametrize("env_id", [ENV_ID, *ENV_IDS])
def test_every_id_makes_the_native_vector_env_with_its_horizon(env_id: str) -> None:
    env = gym.make_vec(env_id, num_envs=2)
    assert isinstance(env.unwrapped, TransportVectorEnv)
    spec = gym.spec(env_id)
    assert env.unwrapped.max_episode_steps == spec.max_episode_steps
    single = gym.make(env_id)
    assert env.unwrapped.scenario == single.unwrapped.scenario
    assert env.single_action_space == single.action_space
    assert env.single_observation_space == single.observation_space


def test_a_training_id_ends_its_episodes_on_the_time_limit() -> None:
    env = gym.make("mrcap/Transport-open-v0")
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
        steps += 1
    assert truncated and not terminated and steps == env.spec.max_episode_steps


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_infos_are_flat_numbers_and_arrays(name: str) -> None:
    env = mrcap_env.parallel_env(scenario=name)
    _, infos = env.reset(seed=0)
    _, _, _, _, step_infos = env.step({a: np.zeros(2) for a in env.agents})
    for info in (*infos.values(), *step_infos.values()):
        assert "reward_progress" in info
        for key, value in info.items():
            assert isinstance(value, bool | int | float | np.ndarray), (key, type(value))
    gym_env = gym.make(ENV_ID, scenario=name)
    _, info = gym_env.reset(seed=0)
    _, _, _, _, step_info = gym_env.step(gym_env.action_space.sample())
    for one in (info, step_info):
        assert {f"reward_{k}" for k in REWARD_TERMS} <= set(one)
        assert all(isinstance(v, bool | int | float | np.ndarray) for v in one.values())


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_spec_json_round_trip_recreates_the_env(name: str) -> None:
    scenario = make_scenario(name)
    for given in (scenario, scenario_to_dict(scenario), json.loads(json.dumps(
            scenario_to_dict(scenario)))):  # fmt: skip
        env = gym.make(ENV_ID, scenario=given, action_mode="twist")
        again = gym.make(EnvSpec.from_json(env.spec.to_json()))
        assert again.unwrapped.scenario == scenario and again.unwrapped.action_mode == "twist"
        first, _ = env.reset(seed=5)
        second, _ = again.reset(seed=5)
        assert first.tobytes() == second.tobytes()


def test_a_mapping_with_overrides_and_a_bad_mapping() -> None:
    data = scenario_to_dict(make_scenario("hw-failure"))
    env = gym.make(ENV_ID, scenario=data, n_robots=4, time_limit=30.0)
    assert env.unwrapped.scenario == make_scenario("hw-failure", time_limit=30.0)
    with pytest.raises(
        ScenarioFileError, match="scenario mapping: robotz: unknown key; did you mean 'robots'"
    ):
        gym.make(ENV_ID, scenario={**data, "robotz": {}})
    fields = dataclasses.asdict(make_scenario("open"))
    with pytest.raises(ScenarioFileError, match="scenario mapping.*n_robots"):
        gym.make(ENV_ID, scenario={**fields, "n_robots": 0})


def test_pettingzoo_api_is_a_pettingzoo_style_module() -> None:
    from pettingzoo import AECEnv, ParallelEnv

    from mrcap_env import pettingzoo_api

    assert pettingzoo_api.parallel_env is mrcap_env.envs.parallel.parallel_env
    assert isinstance(pettingzoo_api.parallel_env(scenario="open"), ParallelEnv)
    assert isinstance(mrcap_env.parallel_env(scenario="open"), ParallelEnv)
    for make in (pettingzoo_api.env, pettingzoo_api.raw_env):
        aec = make(scenario="open")
        assert isinstance(aec, AECEnv)
        aec.reset(seed=0)
        assert aec.agent_selection == "robot_0"


def _agents_of(payload: bytes) -> list[str]:
    """In a worker: unpickle an env maker, build the env, and return its agents."""
    import cloudpickle

    return cloudpickle.loads(payload)().possible_agents


def test_parallel_env_and_a_lambda_over_it_pickle_into_a_spawned_worker() -> None:
    """What Ray/RLlib's `register_env` and TorchRL's `ParallelEnv` do with an env maker."""
    import cloudpickle

    assert pickle.loads(pickle.dumps(mrcap_env.parallel_env)) is mrcap_env.parallel_env
    assert cloudpickle.loads(cloudpickle.dumps(mrcap_env.parallel_env)) is mrcap_env.parallel_env
    makers = [
        cloudpickle.dumps(functools.partial(mrcap_env.parallel_env, "open", n_robots=3)),
        cloudpickle.dumps(lambda: mrcap_env.parallel_env(scenario="open", n_robots=3)),
    ]
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        assert pool.map(_agents_of, makers) == [["robot_0", "robot_1", "robot_2"]] * 2
