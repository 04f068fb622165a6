"""The PettingZoo env: API conformance, parity with Transport-v0, failures, the per-agent expert."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pettingzoo
import pytest
from gymnasium.utils.env_checker import data_equivalence
from pettingzoo.test import (
    api_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    state_test,
)
from pettingzoo.utils.conversions import parallel_to_aec

from mrcap_env import ENV_ID, PRESETS, RobotFailure, make_scenario
from mrcap_env.envs.parallel import TransportParallelEnv, agent_info, parallel_env
from mrcap_env.observation.agent import agent_names
from policies.per_agent import PerAgentExpert, split_joint_action

QUICK_CYCLES = 30


def cycles_past_events(name: str) -> int:
    """Enough env steps to pass the scenario's last robot failure (few if it has none)."""
    scenario = PRESETS[name]
    times = [e.time for e in scenario.events if isinstance(e, RobotFailure)]
    if not times:
        return QUICK_CYCLES
    return int(max(times) / scenario.control_period) + 5


def failure_step(name: str) -> int:
    """Index of the env step during which the scenario's first robot failure happens."""
    scenario = PRESETS[name]
    event = next(e for e in scenario.events if isinstance(e, RobotFailure))
    return int(round(event.time / scenario.control_period))


def first_failure(name: str) -> RobotFailure:
    return next(e for e in PRESETS[name].events if isinstance(e, RobotFailure))


def zeros(env: TransportParallelEnv) -> dict[str, np.ndarray]:
    return {a: np.zeros(2, np.float32) for a in env.agents}


# --- PettingZoo's own tests, for every preset -------------------------------------------------


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("name", PRESETS)
def test_parallel_api(name: str) -> None:
    parallel_api_test(parallel_env(name), num_cycles=cycles_past_events(name))


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("name", PRESETS)
def test_parallel_seed(name: str) -> None:
    parallel_seed_test(lambda: parallel_env(name), num_cycles=QUICK_CYCLES)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("name", PRESETS)
def test_aec_api(name: str) -> None:
    api_test(parallel_to_aec(parallel_env(name)), num_cycles=cycles_past_events(name))


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("name", PRESETS)
def test_state(name: str) -> None:
    state_test(parallel_to_aec(parallel_env(name)), parallel_env(name), cycles_past_events(name))


@pytest.mark.parametrize("name", PRESETS)
def test_render_rgb_array(name: str) -> None:
    def make(render_mode: str | None = None) -> pettingzoo.AECEnv:
        aec = parallel_to_aec(parallel_env(name, render_mode=render_mode))
        aec.metadata = {**aec.metadata, "render_modes": ["rgb_array"]}  # human: see below
        return aec

    render_test(make)


def test_render_human_headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    render_test(
        lambda render_mode=None: parallel_to_aec(parallel_env("open", render_mode=render_mode))
    )


def test_pettingzoo_registry() -> None:
    par = pettingzoo.make("parallel", ENV_ID, scenario="open", n_robots=3)
    assert isinstance(par, TransportParallelEnv) and par.possible_agents == agent_names(3)
    assert isinstance(pettingzoo.make("aec", ENV_ID, scenario="open"), pettingzoo.AECEnv)


# --- spaces and observations ------------------------------------------------------------------


@pytest.mark.parametrize("name", PRESETS)
def test_spaces_and_state_match_the_gymnasium_env(name: str) -> None:
    env = parallel_env(name)
    gym_env = gym.make(ENV_ID, scenario=name)
    n = env.scenario.n_robots
    assert env.possible_agents == [f"robot_{i}" for i in range(n)]
    assert env.state_space == gym_env.observation_space
    for agent in env.possible_agents:
        assert env.action_space(agent) == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        assert env.observation_space(agent).shape == (env.local_layout.size,)
    obs, _ = env.reset(seed=3)
    state = env.state()
    assert env.state_space.contains(state)
    assert state.tobytes() == gym_env.reset(seed=3)[0].tobytes()


def test_local_observation_is_in_each_robots_frame() -> None:
    heading = 0.7
    env = parallel_env("exp1", start=(0.0, 0.0, heading))
    obs, _ = env.reset(seed=0)
    layout, offsets = env.local_layout, env.scenario.formation_offsets
    c, s = np.cos(heading), np.sin(heading)
    to_world = np.array([[c, -s], [s, c]])
    goal_local = to_world.T @ np.asarray(env.scenario.goal[:2])
    for i, agent in enumerate(env.agents):
        view = layout.decode(obs[agent])
        # Robots start at their attachment points, facing the payload heading.
        np.testing.assert_allclose(view["payload_offset"], -offsets[i], atol=1e-9)
        np.testing.assert_allclose(view["payload_heading"], [1.0, 0.0], atol=1e-6)
        np.testing.assert_allclose(view["payload_to_goal"], goal_local, rtol=1e-6)
        neighbours = view["neighbours"]
        for k in range(1, env.scenario.n_robots):
            j = (i + k) % env.scenario.n_robots
            np.testing.assert_allclose(
                neighbours[k - 1], [*(offsets[j] - offsets[i]), 1.0], atol=1e-6
            )
        robot_xy = to_world @ offsets[i]
        nearest = min(
            env.scenario.obstacles,
            key=lambda o: np.hypot(o[0] - robot_xy[0], o[1] - robot_xy[1]) - o[2],
        )
        expected = to_world.T @ (np.asarray(nearest[:2]) - robot_xy)
        np.testing.assert_allclose(view["obstacles"][0], [*expected, nearest[2], 1.0], rtol=1e-5)
        assert view["alive"] == 1.0 and view["time_left"] == 1.0


# --- parity with the Gymnasium env -------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "steps"), [("hw-failure", cycles_past_events("hw-failure")), ("random", 60)]
)
def test_parity_with_gymnasium_env(name: str, steps: int) -> None:
    gym_env = gym.make(ENV_ID, scenario=name)
    env = parallel_env(name)
    n = env.scenario.n_robots
    rng = np.random.default_rng(7)
    gym_obs, gym_info = gym_env.reset(seed=11)
    _, infos = env.reset(seed=11)
    assert env.state().tobytes() == gym_obs.tobytes()
    assert all(data_equivalence(info, agent_info(gym_info)) for info in infos.values())
    left: set[str] = set()
    for _ in range(steps):
        joint = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        for agent in env.possible_agents:
            if agent not in env.agents:
                joint[int(agent.split("_")[1])] = 0.0  # the Gymnasium env ignores dead robots
        gym_obs, gym_reward, gym_term, gym_trunc, gym_info = gym_env.step(joint.reshape(-1))
        acting = env.agents
        _, rewards, terms, truncs, infos = env.step(split_joint_action(joint, acting))
        assert env.state().tobytes() == gym_obs.tobytes()
        assert set(rewards) == set(acting)
        assert all(r == gym_reward for r in rewards.values())
        assert all(data_equivalence(info, agent_info(gym_info)) for info in infos.values())
        assert all(t == gym_trunc for t in truncs.values())
        dead = ~gym_info["alive"]
        for agent in acting:
            assert terms[agent] == (gym_term or bool(dead[int(agent.split("_")[1])]))
        left |= {a for a in acting if terms[a]}
        if gym_term or gym_trunc:
            assert env.agents == []
            break
    if PRESETS[name].events:
        assert left == {f"robot_{first_failure(name).robot}"}


def test_failed_robot_leaves_and_the_rest_carry_on() -> None:
    name = "hw-failure"
    failed = f"robot_{first_failure(name).robot}"
    env = parallel_env(name)
    env.reset(seed=0)
    for _ in range(failure_step(name)):
        env.step(zeros(env))
        assert failed in env.agents
    acting = env.agents
    obs, rewards, terms, truncs, infos = env.step(zeros(env))
    assert set(obs) == set(acting) and terms[failed] and not truncs[failed]
    assert not any(terms[a] for a in acting if a != failed)
    assert env.agents == [a for a in acting if a != failed]
    view = env.local_layout.decode(obs[failed])
    assert view["alive"] == 0.0 and env.observation_space(failed).contains(obs[failed])
    # An action for the robot that left is ignored, unchecked (PettingZoo wrappers send one).
    obs, *_ = env.step({**zeros(env), failed: np.array([np.nan, 5.0])})
    assert failed not in obs and env.agents == [a for a in acting if a != failed]


def test_unpowered_robot_leaves_but_stays_in_view() -> None:
    env = parallel_env("open", events=(RobotFailure(time=0.3, robot=1, mode="unpowered"),))
    env.reset(seed=0)
    while "robot_1" in env.agents:
        obs, _, terms, *_ = env.step(zeros(env))
    assert terms["robot_1"] and env.agents == ["robot_0", "robot_2", "robot_3"]
    # Still attached: its teammates see it, flagged not alive.
    neighbour = env.local_layout.get(obs["robot_0"], "neighbours")[0]
    assert neighbour[2] == 0.0 and np.hypot(*neighbour[:2]) > 0.1


def test_time_limit_is_truncation_not_termination() -> None:
    env = parallel_env("open", time_limit=1.0)
    env.reset(seed=0)
    for _ in range(round(1.0 / env.scenario.control_period)):
        _, _, terms, truncs, _ = env.step(zeros(env))
    assert all(truncs.values()) and not any(terms.values())
    assert env.agents == []
    time = env.world_state.time
    assert env.step({}) == ({}, {}, {}, {}, {})
    assert env.step({a: np.zeros(2) for a in env.possible_agents}) == ({}, {}, {}, {}, {})
    assert env.world_state.time == time
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"robot_9": np.zeros(2)})


def _with(agent: str, action: object) -> object:
    return lambda full: {**full, agent: action}


@pytest.mark.parametrize(
    ("make_actions", "error", "match"),
    [pytest.param(_with("robot_9", [0, 0]), ValueError, "unknown agent", id="unknown"),
     pytest.param(lambda full: {"robot_0": full["robot_0"]}, ValueError,
                  r"no action for live agent\(s\) \['robot_1'", id="missing"),
     pytest.param(lambda full: "fast", TypeError, "dict", id="not-a-dict"),
     pytest.param(_with("robot_0", [np.nan, 0]), ValueError, "robot_0.*NaN", id="nan"),
     pytest.param(_with("robot_1", [np.inf, 0]), ValueError, "robot_1.*inf", id="inf"),
     pytest.param(_with("robot_2", [0, 0, 0]), ValueError, "robot_2.*shape", id="shape"),
     pytest.param(_with("robot_3", ["a", "b"]), ValueError, "robot_3.*numeric", id="dtype")],
)  # fmt: skip
def test_bad_actions_raise(make_actions, error, match) -> None:
    env = parallel_env("open")
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
    env.reset(seed=0)
    with pytest.raises(error, match=match):
        env.step(make_actions({a: np.zeros(2) for a in env.agents}))


def test_out_of_range_actions_are_clipped_and_counted() -> None:
    env = parallel_env("open")
    env.reset(seed=0)
    actions = {a: np.array([1.5, -1.0]) for a in env.agents}
    _, _, _, _, infos = env.step(actions)
    assert infos["robot_0"]["clipped"] == len(env.agents)


# --- the expert, per agent --------------------------------------------------------------------


@pytest.mark.parametrize("name", ["open", "hw-failure"])
def test_per_agent_expert_reaches_goal(name: str) -> None:
    env = parallel_env(name)
    expert = PerAgentExpert(env.scenario, mode="continuous")
    env.reset(seed=0)
    expert.reset(seed=0)
    while env.agents:
        actions = expert(env.state())
        assert set(actions) == set(env.agents)
        assert all(env.action_space(a).contains(act) for a, act in actions.items())
        _, _, terms, truncs, infos = env.step(actions)
    assert all(terms.values()) and not any(truncs.values())
    assert all(info["is_success"] for info in infos.values())
    assert len(infos) == len(env.possible_agents) - len(PRESETS[name].events)


def test_per_agent_expert_answers_for_whom_it_is_asked() -> None:
    scenario = make_scenario("open")
    env = parallel_env(scenario)
    env.reset(seed=0)
    state = env.state()
    state[env.state_layout.slices["robot_alive"]][2] = 0.0
    actions = PerAgentExpert(scenario)(state)
    assert list(actions) == ["robot_0", "robot_1", "robot_3"]
    chosen = PerAgentExpert(scenario)(env.state(), agents=["robot_2"])
    assert list(chosen) == ["robot_2"] and chosen["robot_2"].shape == (2,)
    with pytest.raises(ValueError, match="unknown agent"):
        split_joint_action(np.zeros(8), ["robot_4"])
