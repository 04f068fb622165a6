"""Parameter sharing for Stable-Baselines3: every robot of every env copy is one sub-env.

One SB3 policy then drives every robot: each step, the VecEnv gathers the actions of all its
slots, steps each PettingZoo env copy once with the actions of its live agents, and returns
every slot's local observation, reward and done flag. (SuperSuit's conversion does the same
job but is semi-deprecated; PettingZoo's SB3 tutorial on it is marked broken.)
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from mrcap_env.envs.parallel import parallel_env
from mrcap_env.scenario.config import Scenario
from training.learning.vec_env_base import EpisodeStats, OneEnvVecEnv


class SharedPolicyVecEnv(VecEnv):
    """A `VecEnv` over copies of a `ParallelEnv` whose agents all share one policy.

    Slot `c * m + j` is agent `possible_agents[j]` of copy `c` (m agents per copy), so
    `num_envs = copies * m`. Every agent must have the same observation and action space.

    * A slot's episode is its agent's life: `done` when the agent is terminated or truncated,
      with `info["terminal_observation"]` and `info["TimeLimit.truncated"]` set as SB3 expects
      (truncated and not terminated), and `info["episode"] = {"r", "l", "t"}` (return, length,
      wall time) as a `Monitor` would report it (a failed robot's episode ends with
      `is_success` False). Do not wrap this VecEnv in `VecMonitor`: it would also count the
      idle stretches below as episodes.
    * Dead robots: an agent that leaves while its team carries on (a failed robot) leaves its
      slot idle until the copy's episode ends: observation all zeros (its `alive` flag reads
      0, unlike any robot that acts), reward 0, actions ignored, `info["idle"] = True`. When
      the copy's episode ends the idle slot is done too (not a truncation, so nothing is
      bootstrapped from it) and then starts the next episode with its team. Idle steps never
      enter a real robot's return or value target; they do fill rollout-buffer space and
      enter the policy loss (at the all-zero input).
    * When every agent of a copy is done the copy is reset; the next observation of its slots
      is the new episode's.

    Args:
        env_fns: Functions that each build a fresh `ParallelEnv` copy.
    """

    def __init__(self, env_fns: Sequence[Callable[[], ParallelEnv]]) -> None:
        self.envs = [fn() for fn in env_fns]
        if not self.envs:
            raise ValueError("env_fns is empty: give at least one env constructor")
        if len({id(env) for env in self.envs}) != len(self.envs):
            raise ValueError(
                "env_fns returned the same env instance twice; build a new one per call"
            )
        self.agents = list(self.envs[0].possible_agents)
        first = self.agents[0]
        observation_space = self.envs[0].observation_space(first)
        action_space = self.envs[0].action_space(first)
        for c, env in enumerate(self.envs):
            if list(env.possible_agents) != self.agents:
                raise ValueError(
                    f"env copy {c} has agents {env.possible_agents}, copy 0 has {self.agents}"
                )
            for agent in self.agents:
                if (
                    env.observation_space(agent) != observation_space
                    or env.action_space(agent) != action_space
                ):
                    raise ValueError(
                        f"env copy {c}, agent {agent!r}: parameter sharing needs "
                        "every agent to have the same spaces"
                    )
        self._slot = {agent: j for j, agent in enumerate(self.agents)}
        m = len(self.agents)
        super().__init__(len(self.envs) * m, observation_space, action_space)
        self.buf_obs = np.zeros(
            (self.num_envs, *observation_space.shape), dtype=observation_space.dtype
        )
        self._episodes = EpisodeStats(self.num_envs)
        self._actions = np.zeros((self.num_envs, *action_space.shape), dtype=action_space.dtype)

    # VecEnv API -------------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        m = len(self.agents)
        for c, env in enumerate(self.envs):
            options = self._options[c * m] or None
            self._start(c, *env.reset(seed=self._seeds[c * m], options=options))
        self._reset_seeds()
        self._reset_options()
        return self.buf_obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        m = len(self.agents)
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{"idle": True} for _ in range(self.num_envs)]
        for c, env in enumerate(self.envs):
            base = c * m
            acting = list(env.agents)
            obs, rew, terminated, truncated, info = env.step(
                {a: self._actions[base + self._slot[a]] for a in acting}
            )
            for agent in acting:
                k = base + self._slot[agent]
                rewards[k] = rew[agent]
                self._episodes.returns[k] += rew[agent]
                self._episodes.lengths[k] += 1
                self.buf_obs[k] = obs[agent]
                infos[k] = {
                    **info[agent],
                    "TimeLimit.truncated": bool(truncated[agent] and not terminated[agent]),
                }
                if terminated[agent] or truncated[agent]:
                    dones[k] = True
                    infos[k]["terminal_observation"] = obs[agent].copy()
                    infos[k]["episode"] = self._episodes.pop(k)
                    self.buf_obs[k] = 0.0
            if not env.agents:
                for j in range(m):
                    k = base + j
                    if not dones[k]:  # idle since its robot failed
                        dones[k] = True
                        infos[k].update(
                            {
                                "TimeLimit.truncated": False,
                                "terminal_observation": self.buf_obs[k].copy(),
                            }
                        )
                self._start(c, *env.reset())
        return self.buf_obs.copy(), rewards, dones, infos

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of each slot's env copy (slots of one copy share it)."""
        return [getattr(self._copy(k), attr_name) for k in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute on the env copy of each slot (once per copy)."""
        for c in self._copies(indices):
            setattr(self.envs[c], attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call the method once per env copy; each slot gets its copy's result."""
        results = {
            c: getattr(self.envs[c], method_name)(*method_args, **method_kwargs)
            for c in self._copies(indices)
        }
        return [results[k // len(self.agents)] for k in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Always False: the copies are PettingZoo envs, never Gymnasium-wrapped."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per env copy (not per slot)."""
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"render_mode is {self.render_mode!r}; get_images needs 'rgb_array'", stacklevel=2
            )
            return [None for _ in self.envs]
        return [env.render() for env in self.envs]

    # Helpers ----------------------------------------------------------------------------------

    def _copy(self, slot: int) -> ParallelEnv:
        return self.envs[slot // len(self.agents)]

    def _copies(self, indices: VecEnvIndices) -> list[int]:
        return sorted({k // len(self.agents) for k in self._get_indices(indices)})

    def _start(self, c: int, obs: dict[str, np.ndarray], infos: dict[str, dict]) -> None:
        """Load copy `c`'s first observations; agents absent from the episode idle."""
        base = c * len(self.agents)
        for agent, j in self._slot.items():
            k = base + j
            self.buf_obs[k] = obs[agent] if agent in obs else 0.0
            self.reset_infos[k] = dict(infos.get(agent, {"idle": True}))
            self._episodes.clear(k)


def make_shared_vec_env(
    scenario: str | Scenario = "exp1",
    n_envs: int = 1,
    render_mode: str | None = None,
    **overrides: Any,
) -> SharedPolicyVecEnv:
    """`n_envs` copies of `parallel_env(scenario, **overrides)`: `n_envs * n_robots` slots."""
    if n_envs < 1:
        raise ValueError(f"n_envs={n_envs!r}: must be >= 1")
    return SharedPolicyVecEnv(
        [lambda: parallel_env(scenario, render_mode=render_mode, **overrides)] * n_envs
    )


class SharedBatchVecEnv(OneEnvVecEnv):
    """`SharedPolicyVecEnv`'s slots on the batched world: `teams * n_robots` slots.

    Slot `b * I + i` is robot i of team b of one `TransportVectorEnv`; its observation is the
    multi-agent env's local view (`TransportVectorEnv.agent_observations`), and episodes, idle
    slots of failed robots and infos (`is_success`, `TimeLimit.truncated`,
    `terminal_observation`, `episode`, `idle`) follow `SharedPolicyVecEnv`. A team whose
    episode ends restarts on the same step, its slots then holding the new episode's views.

    Args:
        scenario: Preset name or `Scenario`.
        teams: Number of teams B.
        **overrides: Scenario fields for every team.
    """

    def __init__(self, scenario: str | Scenario = "exp1", teams: int = 1, **overrides: Any) -> None:
        from mrcap_env.envs.vector import TransportVectorEnv

        self.env = TransportVectorEnv(teams, scenario, action_mode="wheels", **overrides)
        self.teams, self.robots = self.env.num_envs, self.env.scenario.n_robots
        low, high = self.env.local_layout.bounds()
        observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        super().__init__(self.teams * self.robots, observation_space, action_space)
        self._team_seeds: list[int | None] = [None] * self.teams
        self._acting = np.ones((self.teams, self.robots), dtype=bool)
        self._episodes = EpisodeStats(self.num_envs)
        self._actions = np.zeros((self.num_envs, 2), dtype=np.float32)
        self._buf = np.zeros((self.num_envs, *observation_space.shape), dtype=np.float32)

    def reset(self) -> VecEnvObs:
        seeds = self._team_seeds if any(s is not None for s in self._team_seeds) else None
        self.env.reset(seed=seeds)
        self._team_seeds = [None] * self.teams
        self._acting[:] = True
        self._episodes.clear()
        self._buf[:] = self.env.agent_observations().reshape(self.num_envs, -1)
        return self._buf.copy()

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Slot k gets `seed + k`; team b's next episode uses its first slot's, `seed + b * I`
        (as `SharedPolicyVecEnv` seeds its copies)."""
        if seed is None:
            seed = int(np.random.default_rng().integers(2**31 - 1))
        self._team_seeds = [seed + b * self.robots for b in range(self.teams)]
        return [seed + k for k in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        B, n = self.teams, self.robots
        acting = self._acting.reshape(-1)
        actions = np.where(acting[:, None], self._actions.reshape(-1, 2), 0.0)
        _, team_reward, terminated, truncated, info = self.env.step(actions.reshape(B, 2 * n))
        over = terminated | truncated
        alive = info["alive"]
        local = self.env.agent_observations().reshape(self.num_envs, -1)
        reward = np.repeat(team_reward, n) * acting
        self._episodes.returns += reward
        self._episodes.lengths += acting
        ended = acting & (np.repeat(over, n) | ~alive.reshape(-1))
        idle_end = ~acting & np.repeat(over, n)
        buf = np.where(acting[:, None], local, 0.0).astype(np.float32)
        success = info["is_success"]
        limit = truncated & ~terminated
        infos: list[dict[str, Any]] = []
        for k in range(self.num_envs):
            b = k // n
            if not acting[k]:
                entry: dict[str, Any] = {"idle": True}
                if idle_end[k]:
                    entry.update(
                        {"TimeLimit.truncated": False, "terminal_observation": self._buf[k].copy()}
                    )
            else:
                entry = {"is_success": bool(success[b]), "TimeLimit.truncated": bool(limit[b])}
                if ended[k]:
                    entry["terminal_observation"] = local[k].copy()
                    entry["episode"] = self._episodes.pop(k)
                    buf[k] = 0.0
            infos.append(entry)
        self._acting = alive & ~over[:, None]
        if over.any():
            self.env.reset(options={"reset_mask": over})
            fresh = self.env.agent_observations()
            slots = np.repeat(over, n)
            buf[slots] = fresh[over].reshape(-1, buf.shape[1])
            self._acting[over] = True
            self._episodes.clear(slots)
        self._buf = buf
        dones = ended | idle_end
        return buf.copy(), reward.astype(np.float32), dones, infos
