"""Coulomb tyres (`traction="coulomb"`, the default): Pymunk's tank pattern.

Each robot's kinematic control body moves with the velocity its wheels command and is tied to
the robot by a `PivotJoint` (traction force) and a `GearJoint` (traction torque), both with
`max_bias = 0` so they act as friction, not springs, up to the grip limit: a robot does not
slide sideways unless something pushes it harder than its tyres can hold.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pymunk

from mrcap_env.scenario.config import Scenario


class Coulomb:
    """Traction joints that stick up to the grip limit; the drive sets the control bodies."""

    acts_on: ClassVar[str] = "control_velocity"

    @staticmethod
    def joints(
        scenario: Scenario, control: pymunk.Body, body: pymunk.Body, load: float
    ) -> tuple[pymunk.PivotJoint, pymunk.GearJoint]:
        """The grip (force limit `load` [N]) and turn (torque limit load * track / 2) joints."""
        grip = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
        grip.max_bias = 0.0
        grip.max_force = load
        turn = pymunk.GearJoint(control, body, 0.0, 1.0)
        turn.max_bias = 0.0
        turn.max_force = load * scenario.robot.track / 2.0
        return grip, turn

    @staticmethod
    def constants(scenario: Scenario) -> tuple[float, ...]:
        return ()

    @staticmethod
    def reads_twist(any_unpowered: bool) -> bool:
        return any_unpowered

    @staticmethod
    def drive(
        heading: np.ndarray,
        twist: np.ndarray | None,
        v: np.ndarray,
        omega: np.ndarray,
        unpowered: np.ndarray,
        constants: tuple,
    ) -> np.ndarray:
        """Control body velocities (n, 3): the commanded (v, omega) along each heading."""
        cos, sin = np.cos(heading), np.sin(heading)
        if twist is not None:
            # Free-rolling wheels: no longitudinal or yaw force, lateral grip only.
            v = np.where(unpowered, twist[:, 0] * cos + twist[:, 1] * sin, v)
            omega = np.where(unpowered, twist[:, 2], omega)
        out = np.empty((len(heading), 3))
        np.multiply(v, cos, out=out[:, 0])
        np.multiply(v, sin, out=out[:, 1])
        out[:, 2] = omega
        return out
