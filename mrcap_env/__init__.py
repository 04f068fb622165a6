"""MR.CAP Gym: multi-robot cooperative object transport on a Pymunk world.

Importing the package registers the Gymnasium env `mrcap/Transport-v0` (any scenario by
keyword, the scenario's own time limit) and one id per use in `ENV_IDS`, for tools that take
only an id (`gym.pprint_registry()` lists them). Every id has a finite `max_episode_steps` and
the native vector env as its vector entry point, both by strings: nothing heavy is imported.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

from gymnasium.envs.registration import register, registry

from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.protocol import TIERS, tier_of
from mrcap_env.scenario.config import Disturbance, RandomLayout, RobotFailure, RobotSpec, Scenario
from mrcap_env.scenario.presets import PRESETS, make_scenario

if TYPE_CHECKING:
    from mrcap_env.envs.parallel import TransportParallelEnv

ENV_ID = "mrcap/Transport-v0"

TRAINING_TIME_LIMITS = {"open": 120.0, "random": 150.0, "random-hard": 150.0}
"""Short horizons [s] of the training ids of each tier (and its variants), a few times what the
team needs at full speed for `open`'s 5 m and for the random layouts' longest start-to-goal
distances. On `open`, rl_zoo3's PPO reached the goal within 500k steps with 120 s and not
within 1M with 60 s (docs/ecosystem.md)."""


SHORT_TIME_LIMITS = {"open": 30.0}
"""Horizons [s] of the short ids (`mrcap/Transport-open-short-v0`, 300 steps, and its twist
variant) for smoke runs and tutorials: about 1.5 times what the team needs at full speed for
`open`'s 5 m, so that an episode ends every few hundred steps. `tiny` (20 s, 1 m) is shorter
still."""

ENTRY_POINT = "mrcap_env.envs.transport:TransportEnv"
VECTOR_ENTRY_POINT = "mrcap_env.envs.vector:TransportVectorEnv"

DEFAULT_MAX_EPISODE_STEPS = max(round(s.time_limit / s.control_period) for s in PRESETS.values())
"""`max_episode_steps` of `ENV_ID`, which takes any scenario: the longest preset's horizon
(9,000 steps, `exp1`'s 900 s). The env truncates at its scenario's own time limit first; a
scenario with a longer one needs `gym.make(ENV_ID, ..., max_episode_steps=N)`."""


def _registered_ids() -> dict[str, dict[str, Any]]:
    """Id -> `register` arguments: one id per preset, the training presets and `tiny` also in
    twist mode, and the short ids of `SHORT_TIME_LIMITS`.

    A tier preset or variant (`mrcap_env.protocol.tier_of`) has its tier's short horizon of
    `TRAINING_TIME_LIMITS` (`time_limit` overridden), every other one its own `time_limit`;
    `max_episode_steps` is the horizon in env steps, so the env's own truncation and
    Gymnasium's `TimeLimit` end the episode on the same step.
    """
    ids: dict[str, dict[str, Any]] = {}

    def add(name: str, kwargs: dict[str, Any], horizon: float, twist: bool) -> None:
        steps = round(horizon / PRESETS[kwargs["scenario"]].control_period)
        ids[f"mrcap/Transport-{name}-v0"] = {"kwargs": kwargs, "max_episode_steps": steps}
        if twist:
            ids[f"mrcap/Transport-{name}-twist-v0"] = {
                "kwargs": {**kwargs, "action_mode": "twist"},
                "max_episode_steps": steps,
            }

    for name, scenario in PRESETS.items():
        tier = tier_of(name)
        if tier is None:
            add(name, {"scenario": name}, scenario.time_limit, twist=name == "tiny")
        else:
            horizon = TRAINING_TIME_LIMITS[tier]
            add(name, {"scenario": name, "time_limit": horizon}, horizon, twist=True)
    for name, horizon in SHORT_TIME_LIMITS.items():
        add(f"{name}-short", {"scenario": name, "time_limit": horizon}, horizon, twist=True)
    return ids


ENV_IDS: dict[str, dict[str, Any]] = _registered_ids()
"""Every registered id but `ENV_ID`, with its `kwargs` and `max_episode_steps`."""

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point=ENTRY_POINT,
        vector_entry_point=VECTOR_ENTRY_POINT,
        max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
    )
for _id, _args in ENV_IDS.items():  # `gym.make_vec` of these: the native vector env
    if _id not in registry:
        register(id=_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT, **_args)


def register_pettingzoo() -> None:
    """Register `ENV_ID` in PettingZoo's parallel and AEC registries, by string entry points.

    Called on importing `mrcap_env.envs.parallel` (so `mrcap_env.pettingzoo_api` too), and by
    `import mrcap_env` if PettingZoo is already imported, which is then free.
    """
    import pettingzoo

    if ENV_ID not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", ENV_ID, "mrcap_env.envs.parallel:parallel_env")
    if ENV_ID not in pettingzoo.aec_registry:
        pettingzoo.register("aec", ENV_ID, "mrcap_env.envs.parallel:env")


if "pettingzoo" in sys.modules:
    register_pettingzoo()


def parallel_env(
    scenario: str | Scenario = "exp1", render_mode: str | None = None, **overrides: Any
) -> TransportParallelEnv:
    """The multi-agent transport env, a native PettingZoo `ParallelEnv` (one agent per robot).

    A plain function (PettingZoo and the physics load on the first call), so cloudpickle and
    pickle send it, or a lambda that calls it, to worker processes (Ray/RLlib's `register_env`,
    TorchRL's `ParallelEnv`). PettingZoo's `env`/`raw_env` are in `mrcap_env.pettingzoo_api`.

    Args:
        scenario: A preset name (`PRESETS`) or a `Scenario`.
        render_mode: None, `"rgb_array"` or `"human"`.
        **overrides: Any `Scenario` or `RobotSpec` field (`n_robots=6`); unknown names raise.
    """
    from mrcap_env.envs.parallel import TransportParallelEnv

    return TransportParallelEnv(scenario, render_mode=render_mode, **overrides)


__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "ENV_ID",
    "ENV_IDS",
    "PRESETS",
    "TIERS",
    "TRAINING_TIME_LIMITS",
    "Disturbance",
    "ObservationLayout",
    "RandomLayout",
    "RobotFailure",
    "RobotSpec",
    "SHORT_TIME_LIMITS",
    "Scenario",
    "make_scenario",
    "parallel_env",
    "register_pettingzoo",
]
