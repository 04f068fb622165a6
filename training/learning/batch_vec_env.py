"""An SB3 `VecEnv` on the batched world: all of a process's envs are teams of one `BatchWorld`.

It wraps `TransportVectorEnv` in same-step autoreset and adds what SB3's `Monitor` and
`DummyVecEnv` would: `info["episode"]` (return `r`, length `l`, wall time `t`) and
`info["terminal_observation"]` when a team's episode ends, and `info["TimeLimit.truncated"]`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.scenario.config import Scenario
from training.learning.vec_env_base import EpisodeStats, OneEnvVecEnv


class BatchVecEnv(OneEnvVecEnv):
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
        self._episodes = EpisodeStats(num_envs)

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.env.reset(seed=seeds)
        self._seeds = [None] * self.num_envs
        self._episodes.clear()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        obs, rewards, terminated, truncated, info = self.env.step(self._actions)
        done = terminated | truncated
        self._episodes.returns += rewards
        self._episodes.lengths += 1
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        source = info.get("final_info", info)
        for b, entry in enumerate(infos):
            data = source if done[b] else info
            entry["is_success"] = bool(data["is_success"][b])
            entry["TimeLimit.truncated"] = bool(truncated[b] and not terminated[b])
        for b in np.flatnonzero(done):
            infos[b]["terminal_observation"] = info["final_obs"][b]
            infos[b]["episode"] = self._episodes.pop(b)
        return obs, rewards.astype(np.float32), done, infos

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is None:
            seed = int(np.random.default_rng().integers(2**31 - 1))
        self._seeds = [seed + b for b in range(self.num_envs)]
        return self._seeds

    def render(self, mode: str | None = None) -> np.ndarray | None:
        return self.env.render()


class BatchAsEnv(gym.Env):
    """A batched SB3 `VecEnv` seen as one Gymnasium env, so SB3's `SubprocVecEnv` can host it.

    `step` takes the (B, ...) actions of every team and returns the (B, ...) observations; the
    per-team rewards, dones and infos travel in `info["batch"]`, and the episode of this outer
    env never ends (each team restarts inside). Only `SubprocBatchVecEnv` should step it.

    Args:
        make: Builds the inner VecEnv (in the worker process).
    """

    def __init__(self, make: Callable[[], VecEnv]) -> None:
        self.venv = make()
        obs_space, act_space = self.venv.observation_space, self.venv.action_space
        n = self.venv.num_envs
        self.observation_space = gym.spaces.Box(
            np.broadcast_to(obs_space.low, (n, *obs_space.shape)),
            np.broadcast_to(obs_space.high, (n, *obs_space.shape)),
            dtype=obs_space.dtype,
        )
        self.action_space = gym.spaces.Box(
            np.broadcast_to(act_space.low, (n, *act_space.shape)),
            np.broadcast_to(act_space.high, (n, *act_space.shape)),
            dtype=act_space.dtype,
        )

    def seed_teams(self, seed: int) -> None:
        """Seed the inner VecEnv's next reset (its slot k gets `seed + k`)."""
        self.venv.seed(seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        if seed is not None:
            self.venv.seed(seed)
        return self.venv.reset(), {}

    def step(self, actions: np.ndarray) -> tuple:
        self.venv.step_async(actions)
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, 0.0, False, False, {"batch": (rewards, dones, infos)}

    def inner_attr(self, name: str) -> Any:
        """The inner VecEnv's first slot's attribute."""
        return self.venv.get_attr(name, indices=[0])[0]

    def set_inner_attr(self, name: str, value: Any) -> None:
        """Set an attribute on the inner VecEnv."""
        self.venv.set_attr(name, value)

    def inner_method(self, name: str, *args: Any, **kwargs: Any) -> Any:
        """Call a method of the inner VecEnv (once; the first slot's result)."""
        return self.venv.env_method(name, *args, indices=[0], **kwargs)[0]

    def close(self) -> None:
        self.venv.close()


class SubprocBatchVecEnv(VecEnv):
    """Batched VecEnvs in worker processes (SB3's `SubprocVecEnv`) seen as one `VecEnv`.

    Slot `p * S + k` is slot k of process p's VecEnv of S slots; `seed(s)` gives it `s + p * S
    + k`, so the slots see the episodes one process of `P * S` slots would.

    Args:
        make: Builds one process's batched VecEnv (picklable: a module-level function or a
            `functools.partial`).
        processes: Worker processes.
        start_method: `multiprocessing` start method (SB3's default when None).
    """

    def __init__(
        self, make: Callable[[], VecEnv], processes: int, start_method: str | None = None
    ) -> None:
        from stable_baselines3.common.vec_env import SubprocVecEnv

        if processes < 1:
            raise ValueError(f"processes={processes!r}: must be >= 1")
        self.workers = SubprocVecEnv(
            [functools.partial(BatchAsEnv, make)] * processes, start_method=start_method
        )
        self.processes = processes
        batch_obs, batch_act = self.workers.observation_space, self.workers.action_space
        self.slots = batch_obs.shape[0]
        super().__init__(
            processes * self.slots,
            gym.spaces.Box(batch_obs.low[0], batch_obs.high[0], dtype=batch_obs.dtype),
            gym.spaces.Box(batch_act.low[0], batch_act.high[0], dtype=batch_act.dtype),
        )

    def reset(self) -> np.ndarray:
        obs = self.workers.reset()
        return obs.reshape(self.num_envs, *self.observation_space.shape)

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is None:
            seed = int(np.random.default_rng().integers(2**31 - 1))
        for p in range(self.processes):
            self.workers.env_method("seed_teams", seed + p * self.slots, indices=[p])
        return [seed + k for k in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions).reshape(self.processes, self.slots, *self.action_space.shape)
        self.workers.step_async(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        obs, _, _, outer = self.workers.step_wait()
        rewards = np.concatenate([info["batch"][0] for info in outer])
        dones = np.concatenate([info["batch"][1] for info in outer])
        infos = [entry for info in outer for entry in info["batch"][2]]
        return obs.reshape(self.num_envs, *self.observation_space.shape), rewards, dones, infos

    def close(self) -> None:
        self.workers.close()

    def render(self, mode: str | None = None) -> np.ndarray | None:
        return self.workers.env_method("render", indices=[0])[0]

    def _process(self, indices: VecEnvIndices) -> list[int]:
        return sorted({k // self.slots for k in self._get_indices(indices)})

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        values = {
            p: self.workers.env_method("inner_attr", attr_name, indices=[p])[0]
            for p in self._process(indices)
        }
        return [values[k // self.slots] for k in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for p in self._process(indices):
            self.workers.env_method("set_inner_attr", attr_name, value, indices=[p])

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        values = {
            p: self.workers.env_method(
                "inner_method", method_name, *method_args, indices=[p], **kwargs
            )[0]
            for p in self._process(indices)
        }
        return [values[k // self.slots] for k in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
