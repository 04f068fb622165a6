"""An SB3 `VecEnv` on the batched world: all of a process's envs are teams of one Pymunk space.

It wraps `TransportVectorEnv` in same-step autoreset and adds what SB3's `Monitor` and
`DummyVecEnv` would: `info["episode"]` (return `r`, length `l`, wall time `t`) and
`info["terminal_observation"]` when a team's episode ends, and `info["TimeLimit.truncated"]`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.scenario.config import Scenario


class BatchVecEnv(VecEnv):
    """`num_envs` teams of `mrcap/Transport-v0` as one SB3 `VecEnv`.

    Args:
        scenario: Preset name or `Scenario`.
        num_envs: Number of teams.
        action_mode: "wheels" or "twist".
        **overrides: Scenario fields for every team.
    """

    def __init__(
        self,
        scenario: str | Scenario,
        num_envs: int,
        action_mode: str = "wheels",
        **overrides: Any,
    ) -> None:
        self.env = TransportVectorEnv(
            num_envs, scenario, action_mode=action_mode, autoreset_mode="same_step", **overrides
        )
        super().__init__(num_envs, self.env.single_observation_space, self.env.single_action_space)
        self._seeds: list[int | None] = [None] * num_envs
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(num_envs)
        self._lengths = np.zeros(num_envs, dtype=int)
        self._started = time.time()

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.env.reset(seed=seeds)
        self._seeds = [None] * self.num_envs
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        obs, rewards, terminated, truncated, info = self.env.step(self._actions)
        done = terminated | truncated
        self._returns += rewards
        self._lengths += 1
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        source = info.get("final_info", info)
        for b, entry in enumerate(infos):
            data = source if done[b] else info
            entry["is_success"] = bool(data["is_success"][b])
            entry["TimeLimit.truncated"] = bool(truncated[b] and not terminated[b])
        for b in np.flatnonzero(done):
            infos[b]["terminal_observation"] = info["final_obs"][b]
            infos[b]["episode"] = {
                "r": float(self._returns[b]),
                "l": int(self._lengths[b]),
                "t": round(time.time() - self._started, 6),
            }
            self._returns[b] = 0.0
            self._lengths[b] = 0
        return obs, rewards.astype(np.float32), done, infos

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is None:
            seed = int(np.random.default_rng().integers(2**31 - 1))
        self._seeds = [seed + b for b in range(self.num_envs)]
        return self._seeds

    def close(self) -> None:
        self.env.close()

    def render(self, mode: str | None = None) -> np.ndarray | None:
        return self.env.render()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        method = getattr(self.env, method_name)
        return [method(*method_args, **kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
