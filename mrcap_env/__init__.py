"""MR.CAP Gym: multi-robot cooperative object transport on a Pymunk world.

Importing the package registers the Gymnasium env `mrcap/Transport-v0`.
"""

from gymnasium.envs.registration import register, registry

from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.scenario.config import Disturbance, RandomLayout, RobotFailure, RobotSpec, Scenario
from mrcap_env.scenario.presets import PRESETS, make_scenario

ENV_ID = "mrcap/Transport-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="mrcap_env.envs.transport:TransportEnv",
        vector_entry_point="mrcap_env.envs.vector:TransportVectorEnv",
    )

from mrcap_env.envs.parallel import parallel_env  # noqa: E402  (after registration)

__all__ = [
    "ENV_ID",
    "PRESETS",
    "Disturbance",
    "ObservationLayout",
    "RandomLayout",
    "RobotFailure",
    "RobotSpec",
    "Scenario",
    "make_scenario",
    "parallel_env",
]
