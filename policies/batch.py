"""Policies over a batch of teams: `policy(obs (B, D), active (B,)) -> actions (B, A)`.

`batch_policy(policies)` gives `policies.expert.BatchExpert` when every team's policy is a
`PlannerExpert` (its tracking vectorised over the batch), else `PerTeam`, which calls
each team's policy on its own row. Both remember each team's episode; `reset(b, seed)` starts
team b's next one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from policies.expert import BatchExpert, PlannerExpert
from policies.policy import Policy


class BatchPolicy(Protocol):
    """What a batched rollout needs of the teams' policies."""

    def __len__(self) -> int: ...

    def __call__(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray: ...

    def reset(self, b: int, seed: int | None = None) -> None: ...

    def plans(self, b: int) -> int: ...

    def last_info(self, b: int) -> dict[str, Any]: ...


class PerTeam:
    """Team b's observation row goes to `policies[b]`; rows not `active` get zeros.

    Args:
        policies: One policy per team (distinct objects: each keeps its episode's state).
    """

    def __init__(self, policies: Sequence[Policy]) -> None:
        if not policies:
            raise ValueError("PerTeam needs at least one policy")
        if len({id(p) for p in policies}) != len(policies):
            raise ValueError("PerTeam needs one policy object per team, not shared ones")
        self.policies = list(policies)
        self._size: int | None = None

    def __len__(self) -> int:
        return len(self.policies)

    def __call__(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        obs = np.asarray(obs)
        active = np.ones(len(obs), bool) if active is None else np.asarray(active, bool)
        rows = {int(b): np.asarray(self.policies[b](obs[b])) for b in np.flatnonzero(active)}
        if rows:
            self._size = next(iter(rows.values())).size
        out = np.zeros((len(obs), self._size or 0), np.float32)
        for b, action in rows.items():
            out[b] = action.reshape(-1)
        return out

    def reset(self, b: int, seed: int | None = None) -> None:
        self.policies[b].reset(seed=seed)

    def plans(self, b: int) -> int:
        return getattr(self.policies[b], "stats", {}).get("plans", 0)

    def last_info(self, b: int) -> dict[str, Any]:
        return getattr(self.policies[b], "last_info", {})


def batch_policy(policies: Sequence[Policy]) -> BatchExpert | PerTeam:
    """The batched form of one policy per team (see the module docstring)."""
    if all(type(p) is PlannerExpert for p in policies):
        return BatchExpert(list(policies))
    return PerTeam(policies)
