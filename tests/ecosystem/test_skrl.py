"""skrl's PettingZoo wrapper (what its MAPPO and IPPO step) on the multi-agent env."""

from __future__ import annotations

import pytest
import torch

import mrcap_env
from mrcap_env import RobotFailure

pytest.importorskip("skrl")

FAILURE = (RobotFailure(time=1.0, robot=1, mode="detach"),)


def _step_past_the_failure(env, steps: int = 30) -> list[set[str]]:
    """Zero actions for every agent; the agents each step's observations hold."""
    env.reset()
    seen = []
    for _ in range(steps):
        actions = {uid: torch.zeros((1, 2)) for uid in env.possible_agents}
        observations, *_ = env.step(actions)
        seen.append(set(observations))
    return seen


def test_with_black_death_every_agent_is_there_at_every_step() -> None:
    import supersuit as ss
    from skrl.envs.wrappers.torch import wrap_env

    parallel = ss.black_death_v3(mrcap_env.parallel_env(scenario="tiny", events=FAILURE))
    env = wrap_env(parallel, wrapper="pettingzoo")
    assert env.possible_agents == ["robot_0", "robot_1"]
    assert all(agents == {"robot_0", "robot_1"} for agents in _step_past_the_failure(env))


def test_without_black_death_the_failed_agent_drops_out() -> None:
    """Why MAPPO needs `black_death_v3` on a failure preset: it reads every agent's data."""
    from skrl.envs.wrappers.torch import wrap_env

    env = wrap_env(mrcap_env.parallel_env(scenario="tiny", events=FAILURE), wrapper="pettingzoo")
    seen = _step_past_the_failure(env)
    assert seen[0] == {"robot_0", "robot_1"} and seen[-1] == {"robot_0"}
