"""The multi-agent PettingZoo env: one agent per robot, over the same world as Transport-v0.

Importing this module registers `mrcap/Transport-v0` in PettingZoo's parallel and AEC
registries (`pettingzoo.make("parallel", "mrcap/Transport-v0", scenario="open")`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from mrcap_env import register_pettingzoo
from mrcap_env.envs.transport import TransportEnv, check_action
from mrcap_env.observation.agent import AgentObservationLayout, agent_names
from mrcap_env.scenario.config import Scenario
from mrcap_env.state import WorldState


class TransportParallelEnv(ParallelEnv):
    """Each robot of the transport team is an agent; the team shares one reward.

    | | |
    |---|---|
    | Import | `from mrcap_env.envs.parallel import parallel_env` |
    | Actions | Continuous |
    | Parallel API | Yes (native; `parallel_to_aec` gives the AEC view) |
    | Manual Control | No |
    | Agents | `agents = ["robot_0", ..., "robot_{I-1}"]` (I = `n_robots`, 4 in every preset) |
    | Action Shape | `(2,)` |
    | Action Values | `Box(-1, 1, (2,), float32)` |
    | Observation Shape | `(10 + 3 I + 4 K,)` (54 for I = 4 robots, K = 8 obstacle slots) |
    | Observation Values | `Box(low, high, float32)`, lengths within +-1e4 m |
    | State Shape | `(12 + 7 I + 4 K,)` (72 for I = 4, K = 8): the Gymnasium env's observation |
    | State Values | `Box(low, high, float32)`, as `ObservationLayout.bounds()` |

    ## Description
    The world, events, rewards and episode ends of `mrcap/Transport-v0` (see `TransportEnv`),
    seen by every robot on its own. Physics steps once per joint action: `step` takes every
    live agent's action at once and advances the world by one control period.

    ## Action Space
    Each agent sends its own left, right wheel speed / `max_wheel_speed`. Finite values outside
    [-1, 1] are clipped (counted in `info["clipped"]`). `ValueError` for NaN, inf, a wrong
    shape, a missing live agent, or an action for an agent name that never existed. Actions
    for agents that have left (a failed robot, or everyone once the episode is over) are
    ignored without being checked, as PettingZoo's own envs and wrappers (SuperSuit's
    `black_death_v3`, TorchRL's `PettingZooWrapper`) expect; `step({})` or any step after the
    last agent left returns five empty dicts and does not advance the world.

    ## Observation Space
    A local, fixed-shape vector in the robot's own frame built by `AgentObservationLayout`
    (see its table): the payload relative to the robot, the goal relative to the payload, the
    payload twist, its wheels, its teammates, the K nearest obstacles, the time left.
    `env.local_layout.decode(obs)` names every slice. `state()` is the global observation of
    the Gymnasium env (`env.state_layout`, an `ObservationLayout`), bit for bit, for
    centralised critics and the expert.

    ## Rewards
    Shared: every agent that acted gets the same team reward, the Gymnasium env's weighted
    sum of `progress`, `collision`, `joint_stress`, `effort` and `success`. Each agent's
    `info` is its own copy of the Gymnasium env's info, flat (`agent_info`): every value a
    number or an array, so tools can stack them (`reward_progress`, ..., `is_success`,
    `alive`).

    ## Episode End
    A robot that fails (a `RobotFailure` event, `detach` or `unpowered`) gets
    `terminations[agent] = True` on that step and leaves `agents`; the others carry on, and
    the failed robot's wheels are held at zero. Success terminates every live agent. The time
    limit truncates every live agent (`truncations`, never `terminations`). After either,
    `agents == []`; call `reset()` (until then, steps return empty dicts).

    ## Arguments
    `parallel_env(scenario="exp1", render_mode=None, **overrides)` with the arguments of
    `gym.make("mrcap/Transport-v0", ...)` (wheel actions only).

    ## Version History
    * v0: initial release.
    """

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "name": "mrcap_transport_v0",
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(
        self, scenario: str | Scenario = "exp1", render_mode: str | None = None, **overrides: Any
    ) -> None:
        self.core = TransportEnv(
            scenario, render_mode=render_mode, action_mode="wheels", **overrides
        )
        """The centralised env whose world this one steps; read it, never step it."""
        self.scenario = self.core.scenario
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.core.metadata["render_fps"]}
        n = self.scenario.n_robots
        self.possible_agents = agent_names(n)
        self.agents: list[str] = []
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self.local_layout = AgentObservationLayout(n, self.scenario.n_obstacle_obs)
        self.state_layout = self.core.layout
        low, high = self.local_layout.bounds()
        self.observation_spaces = {
            a: spaces.Box(low, high, dtype=np.float32) for a in self.possible_agents
        }
        self.action_spaces = {
            a: spaces.Box(-1.0, 1.0, (2,), np.float32) for a in self.possible_agents
        }
        self.state_space = self.core.observation_space
        self._global: np.ndarray | None = None

    # PettingZoo API ---------------------------------------------------------------------------

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        self._global, info = self.core.reset(seed=seed, options=options)
        self.agents = self.possible_agents[:]
        local = self._observe()
        return (
            {a: local[i] for a, i in self._index.items()},
            {a: agent_info(info) for a in self.agents},
        )

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        joint = self._joint_action(actions)
        acting = self.agents
        if not acting:  # the episode is over: nothing steps, as PettingZoo's own envs do
            return {}, {}, {}, {}, {}
        self._global, reward, terminated, truncated, info = self.core.step(joint.reshape(-1))
        alive = self.core.state.robot_alive
        local = self._observe()
        index = self._index
        self.agents = [] if terminated or truncated else [a for a in acting if alive[index[a]]]
        return (
            {a: local[index[a]] for a in acting},
            dict.fromkeys(acting, reward),
            {a: bool(terminated or not alive[index[a]]) for a in acting},
            dict.fromkeys(acting, truncated),
            {a: agent_info(info) for a in acting},
        )

    def state(self) -> np.ndarray:
        """The global observation: what `mrcap/Transport-v0` returns for the same world."""
        if self._global is None:
            raise RuntimeError("call reset() before state()")
        return self._global.copy()

    def render(self) -> np.ndarray | None:
        return self.core.render()

    def close(self) -> None:
        self.core.close()

    # Helpers ----------------------------------------------------------------------------------

    @property
    def world_state(self) -> WorldState:
        """The last measured world state (poses, forces, alive flags)."""
        return self.core.state

    def _joint_action(self, actions: Mapping[str, Any]) -> np.ndarray:
        """(I, 2) normalised wheel speeds from a dict of live agents' actions (0 for the rest)."""
        if self._global is None:
            raise RuntimeError("call reset() before step()")
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict {{agent: action}}, not {type(actions)}")
        unknown = sorted(str(a) for a in actions if a not in self._index)
        if unknown:
            raise ValueError(
                f"actions for unknown agent(s) {unknown}; agents are "
                f"{self.possible_agents[0]} ... {self.possible_agents[-1]}"
            )
        live = set(self.agents)
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(
                f"no action for live agent(s) {missing}; every agent in env.agents must act"
            )
        joint = np.zeros((self.scenario.n_robots, 2))
        for agent, action in actions.items():
            if agent not in live:  # it has left: its action is ignored, unchecked
                continue
            try:
                joint[self._index[agent]] = check_action(action, (2,))
            except ValueError as err:
                raise ValueError(f"actions[{agent!r}]: {err}") from None
        return joint

    def _observe(self) -> np.ndarray:
        core = self.core
        return self.local_layout.build(
            core.measured_state,
            core.goal,
            core.obstacles,
            self.scenario.robot.max_wheel_speed,
            self.scenario.time_limit,
        )


def agent_info(info: dict[str, Any]) -> dict[str, Any]:
    """An agent's own copy of the Gymnasium env's flat `info` (numbers and arrays only)."""
    return {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in info.items()}


def parallel_env(
    scenario: str | Scenario = "exp1", render_mode: str | None = None, **overrides: Any
) -> TransportParallelEnv:
    """The multi-agent transport env (native `ParallelEnv`); see `TransportParallelEnv`.

    Args:
        scenario: A preset name (`mrcap_env.PRESETS`) or a `Scenario`.
        render_mode: None, `"rgb_array"` or `"human"`.
        **overrides: Any `Scenario` or `RobotSpec` field (`n_robots=6`); unknown names raise.
    """
    return TransportParallelEnv(scenario, render_mode=render_mode, **overrides)


def env(
    scenario: str | Scenario = "exp1", render_mode: str | None = None, **overrides: Any
) -> AECEnv:
    """The same env through PettingZoo's AEC API (`parallel_to_aec(parallel_env(...))`)."""
    return parallel_to_aec(parallel_env(scenario, render_mode=render_mode, **overrides))


register_pettingzoo()
