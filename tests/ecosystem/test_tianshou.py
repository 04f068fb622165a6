"""Tianshou's `PettingZooEnv` and `Collector` on the AEC env, as docs/ecosystem.md writes them."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("tianshou")


def test_the_docs_recipe_collects_whole_episodes_past_a_failure(tmp_path, doc_blocks, run_block):
    (recipe,) = doc_blocks("Tianshou", "python")
    check = "\nprint(stats.n_collected_episodes, *stats.lens)"
    done = run_block(recipe + check, "python", tmp_path)
    # 2 episodes of 2 agents x 200 steps, plus black death's last step for both agents.
    assert done.stdout.split()[-3:] == ["2", "402", "402"]


def test_without_black_death_a_failure_ends_tianshous_episode() -> None:
    """Tianshou's `PettingZooEnv` ends the episode when the agent that acted terminates."""
    from tianshou.algorithm.algorithm_base import RandomActionPolicy
    from tianshou.algorithm.multiagent.marl import MultiAgentPolicy
    from tianshou.data import Collector, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv, PettingZooEnv

    from mrcap_env import RobotFailure, pettingzoo_api

    failure = (RobotFailure(time=1.0, robot=1, mode="detach"),)

    def make() -> PettingZooEnv:
        return PettingZooEnv(pettingzoo_api.env(scenario="tiny", events=failure))

    env = make()
    policy = MultiAgentPolicy({a: RandomActionPolicy(env.action_space) for a in env.agents})
    collector = Collector(policy, DummyVectorEnv([make]), VectorReplayBuffer(1000, 1))
    collector.reset()
    stats = collector.collect(n_episode=1)
    assert stats.n_collected_episodes == 1 and np.all(stats.lens < 40)
