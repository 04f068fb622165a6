"""The factor-graph expert's joint action split per robot, for the multi-agent env.

The expert plans for the whole team from the global observation (`env.state()` of the
PettingZoo env, the Gymnasium env's observation); this module hands each robot its share, so
a MARL dataset or a DAgger loop can label every agent's local observation with its own action.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from mrcap_env.observation.agent import agent_index, agent_names
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.presets import make_scenario
from policies.expert import Mode, PlannerExpert


def split_joint_action(joint: np.ndarray, agents: Iterable[str]) -> dict[str, np.ndarray]:
    """`{agent: (2,) float32}` from a joint wheel action (2 I,) of the Gymnasium env."""
    pairs = np.asarray(joint, dtype=np.float32).reshape(-1, 2)
    return {agent: pairs[agent_index(agent, len(pairs))].copy() for agent in agents}


class PerAgentExpert:
    """`expert(state) -> {agent: action}`: `PlannerExpert` per robot (wheel actions).

    Call it once per env step with `env.state()`: the expert keeps its plan between calls, so
    query every robot from the one dict it returns (`expert(env.state())["robot_2"]`).

    Args:
        scenario: Preset name or `Scenario` the env runs.
        mode: ``"continuous"`` (default; the fastest) or ``"paper"``.
        expert: A ready `PlannerExpert` in wheels action mode (then `mode` is ignored).
    """

    def __init__(
        self,
        scenario: str | Scenario = "exp1",
        *,
        mode: Mode = "continuous",
        expert: PlannerExpert | None = None,
    ) -> None:
        self.scenario = make_scenario(scenario) if isinstance(scenario, str) else scenario
        self.expert = expert or PlannerExpert(self.scenario, mode=mode)
        if self.expert.action_mode != "wheels":
            raise ValueError(
                f"expert.action_mode={self.expert.action_mode!r}: per-agent actions need 'wheels'"
            )
        self.agents = agent_names(self.scenario.n_robots)
        self._layout = ObservationLayout(self.scenario.n_robots, self.scenario.n_obstacle_obs)

    @property
    def last_info(self) -> dict[str, Any]:
        """The expert's latest solver status, iterations, cost and solve time."""
        return self.expert.last_info

    def reset(self, seed: int | None = None) -> None:
        """Forget the episode."""
        self.expert.reset(seed=seed)

    def __call__(
        self, state: np.ndarray, agents: Iterable[str] | None = None
    ) -> dict[str, np.ndarray]:
        """Each agent's (2,) float32 normalised wheel speeds for the global observation `state`.

        Args:
            state: The global observation (`env.state()`).
            agents: Whom to answer for; default the robots alive in `state`, which is the
                env's `agents` while the episode runs.
        """
        joint = self.expert(state)
        if agents is None:
            alive = self._layout.flag(state, "robot_alive")
            agents = [a for a, ok in zip(self.agents, alive, strict=True) if ok]
        return split_joint_action(joint, agents)
