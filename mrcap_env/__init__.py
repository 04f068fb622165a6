"""MR.CAP Gym: multi-robot cooperative object transport on a Pymunk world.

Importing the package registers the Gymnasium env `mrcap/Transport-v0` (any scenario by
keyword, the scenario's own time limit) and one id per use in `ENV_IDS`, each with a finite
`max_episode_steps`, for tools that take only an id (`gym.pprint_registry()` lists them).
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

from gymnasium.envs.registration import register, registry

from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.scenario.config import Disturbance, RandomLayout, RobotFailure, RobotSpec, Scenario
from mrcap_env.scenario.presets import PRESETS, make_scenario

if TYPE_CHECKING:
    from mrcap_env.envs.parallel import TransportParallelEnv

ENV_ID = "mrcap/Transport-v0"

TRAINING_TIME_LIMITS = {"open": 120.0, "random": 150.0}
"""Short horizons [s] of the training ids, a few times what the team needs at full speed for
`open`'s 5 m and for `random`'s longest start-to-goal distances. On `open`, rl_zoo3's PPO
reached the goal within 500k steps with 120 s and not within 1M with 60 s (docs/ecosystem.md)."""


def _registered_ids() -> dict[str, dict[str, Any]]:
    """Id -> `register` arguments: one id per preset, the training presets also in twist mode.

    A preset of `TRAINING_TIME_LIMITS` has a short horizon (`time_limit` overridden), every
    other one its own `time_limit`; `max_episode_steps` is the horizon in env steps, so the
    env's own truncation and Gymnasium's `TimeLimit` end the episode on the same step.
    """
    ids: dict[str, dict[str, Any]] = {}
    for name, scenario in PRESETS.items():
        kwargs: dict[str, Any] = {"scenario": name}
        horizon = scenario.time_limit
        if name in TRAINING_TIME_LIMITS:
            horizon = TRAINING_TIME_LIMITS[name]
            kwargs["time_limit"] = horizon
        steps = round(horizon / scenario.control_period)
        ids[f"mrcap/Transport-{name}-v0"] = {"kwargs": kwargs, "max_episode_steps": steps}
        if name in TRAINING_TIME_LIMITS:
            ids[f"mrcap/Transport-{name}-twist-v0"] = {
                "kwargs": {**kwargs, "action_mode": "twist"},
                "max_episode_steps": steps,
            }
    return ids


ENV_IDS: dict[str, dict[str, Any]] = _registered_ids()
"""Every registered id but `ENV_ID`, with its `kwargs` and `max_episode_steps`."""

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="mrcap_env.envs.transport:TransportEnv",
        vector_entry_point="mrcap_env.envs.vector:TransportVectorEnv",
    )
for _id, _args in ENV_IDS.items():  # `gym.make_vec` of these: Gymnasium's sync/async vector envs
    if _id not in registry:
        register(id=_id, entry_point="mrcap_env.envs.transport:TransportEnv", **_args)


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
    "ENV_ID",
    "ENV_IDS",
    "PRESETS",
    "TRAINING_TIME_LIMITS",
    "Disturbance",
    "ObservationLayout",
    "RandomLayout",
    "RobotFailure",
    "RobotSpec",
    "Scenario",
    "make_scenario",
    "parallel_env",
    "register_pettingzoo",
]
