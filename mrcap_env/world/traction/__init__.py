"""Tyre models (`Scenario.traction`): how each robot's wheels hold the ground.

One module per model, each holding a class with the `TractionModel` interface; `MODELS` names
them. Both the single and the batched world build their robots' traction joints and drive
them through the model, so a new tyre model is one module plus one entry here. This package's
own import stays free of Pymunk (the scenario config reads `MODELS` for its names).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np

if TYPE_CHECKING:
    from mrcap_env.scenario.config import Scenario

GRAVITY = 9.81
"""Only used for the tyres' normal load [m/s^2]."""


def grip_limit(scenario: Scenario) -> float:
    """Traction force limit of one robot's tyres [N]: mu * (robot mass + payload share) * g."""
    share = scenario.payload_mass / scenario.n_robots
    return (scenario.robot.mass + share) * GRAVITY * scenario.friction


MODELS: dict[str, str] = {
    "coulomb": "mrcap_env.world.traction.coulomb:Coulomb",
    "slip": "mrcap_env.world.traction.slip:Slip",
}
"""Name (`Scenario.traction`) -> "module:class" of the tyre model."""


class TractionModel(Protocol):
    """What the worlds need of a tyre model.

    At every physics step the world reads its attached robots' headings (and, when
    `reads_twist`, their twists), calls `drive`, and then either sets each control body's
    velocity to the result (`acts_on = "control_velocity"`) or adds the result to each robot's
    force for the coming step (`acts_on = "robot_force"`).
    """

    acts_on: ClassVar[str]

    @staticmethod
    def joints(scenario: Scenario, control: Any, body: Any, load: float) -> tuple:
        """The Pymunk constraints between a robot's control body and its body (may be none);
        `load` [N] is the grip limit of its tyres (`grip_limit`)."""
        ...

    @staticmethod
    def constants(scenario: Scenario) -> tuple[float, ...]:
        """The per-robot numbers `drive` needs, for the robots of `scenario`."""
        ...

    @staticmethod
    def reads_twist(any_unpowered: bool) -> bool:
        """Whether `drive` needs the robots' twists (else `twist` is None)."""
        ...

    @staticmethod
    def drive(
        heading: np.ndarray,
        twist: np.ndarray | None,
        v: np.ndarray,
        omega: np.ndarray,
        unpowered: np.ndarray,
        constants: tuple,
    ) -> np.ndarray:
        """(n, 3) control velocities vx, vy [m/s], omega [rad/s] or ground forces fx, fy [N],
        torque [N m] of n robots.

        Args:
            heading: (n,) robot headings [rad]; twist: (n, 3) vx, vy [m/s], omega [rad/s].
            v, omega: (n,) commanded forward speeds [m/s] and yaw rates [rad/s].
            unpowered: (n,) robots whose wheels roll freely.
            constants: `constants` of the robots, each entry a number or an (n,) array.
        """
        ...


def traction_model(name: str) -> type[TractionModel]:
    """The tyre model class named `name` (a key of `MODELS`)."""
    module, _, attribute = MODELS[name].partition(":")
    return getattr(importlib.import_module(module), attribute)
