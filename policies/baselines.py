"""Reference points for learned agents: `--policy random` and `--policy zero`.

`random` draws every action uniformly from [-1, 1] (seeded by `reset(seed)`, so a scoreboard
episode is reproducible); `zero` always sends 0 (the robots stand still). Both act in the
env's action mode (wheels: 2 I values, twist: 3).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mrcap_env.scenario.config import Scenario
from policies.policy import Factory, Policy


def action_size(scenario: Scenario, action_mode: str) -> int:
    """Length of an action of `mrcap/Transport-v0` in `action_mode`."""
    if action_mode not in ("wheels", "twist"):
        raise ValueError(f"action_mode={action_mode!r}: must be 'wheels' or 'twist'")
    return 2 * scenario.n_robots if action_mode == "wheels" else 3


class RandomPolicy:
    """Uniform random actions in [-1, 1], from a generator seeded at every reset."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.rng = np.random.default_rng(0)
        self.last_info: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, self.size).astype(np.float32)


class ZeroPolicy:
    """Always the zero action."""

    def __init__(self, size: int) -> None:
        self.action = np.zeros(size, dtype=np.float32)
        self.last_info: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.action.copy()


def _random(scenario: Scenario, action_mode: str, mode: str, arg: str | None, **_: Any) -> Policy:
    return RandomPolicy(action_size(scenario, action_mode))


def _zero(scenario: Scenario, action_mode: str, mode: str, arg: str | None, **_: Any) -> Policy:
    return ZeroPolicy(action_size(scenario, action_mode))


POLICIES: dict[str, Factory] = {"random": _random, "zero": _zero}
"""`--policy` names of this module (read by `policies.catalog`)."""
