"""What the project's SB3 `VecEnv`s share: per-slot episode statistics, and the plumbing of a
VecEnv whose slots all live in one (batched) env."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices


class EpisodeStats:
    """The running return and length of every slot's episode, as SB3's `Monitor` reports them.

    Args:
        slots: Number of slots.
    """

    def __init__(self, slots: int) -> None:
        self.returns = np.zeros(slots)
        self.lengths = np.zeros(slots, dtype=int)
        self._started = time.perf_counter()

    def clear(self, slots: Any = slice(None)) -> None:
        """Start new episodes in `slots` (all by default)."""
        self.returns[slots] = 0.0
        self.lengths[slots] = 0

    def pop(self, k: int) -> dict[str, float]:
        """`info["episode"]` of slot `k`'s finished episode (return r, length l, wall time t
        [s] since the VecEnv was built); the slot starts a new one."""
        stats = {
            "r": float(self.returns[k]),
            "l": int(self.lengths[k]),
            "t": round(time.perf_counter() - self._started, 6),
        }
        self.clear(k)
        return stats


class OneEnvVecEnv(VecEnv):
    """A VecEnv whose slots all live in `self.env`: attributes and methods are that env's,
    a method is called once whatever the indices, and nothing is Gymnasium-wrapped."""

    env: Any

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
