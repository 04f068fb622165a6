"""Slip tyres (`traction="slip"`): ground forces proportional to each wheel's slip.

No traction joints: at every physics step each wheel pushes on the ground in proportion to its
slip (its velocity minus the commanded one), `slip_damping` [N s/m], up to half the grip limit,
as a force on the robot that the joints then share. A formation held in stress by a slip
relaxes once the commands agree (docs/learned.md).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import pymunk

from mrcap_env.scenario.config import Scenario
from mrcap_env.world.traction import grip_limit


class Slip:
    """No traction joints; the drive adds each robot's tyre forces (`slip_forces`)."""

    acts_on: ClassVar[str] = "robot_force"

    @staticmethod
    def joints(scenario: Scenario, control: pymunk.Body, body: pymunk.Body, load: float) -> tuple:
        return ()

    @staticmethod
    def constants(scenario: Scenario) -> tuple[float, ...]:
        return slip_tyres(scenario)

    @staticmethod
    def reads_twist(any_unpowered: bool) -> bool:
        return True

    @staticmethod
    def drive(
        heading: np.ndarray,
        twist: np.ndarray | None,
        v: np.ndarray,
        omega: np.ndarray,
        unpowered: np.ndarray,
        constants: tuple,
    ) -> np.ndarray:
        """Ground forces (n, 3) of the robots' tyres over the coming step (`slip_forces`)."""
        return slip_forces(heading, twist, v, omega, unpowered, constants)


def slip_forces(
    heading: np.ndarray,
    twist: np.ndarray,
    v: np.ndarray,
    omega: np.ndarray,
    unpowered: np.ndarray,
    tyres: tuple[float, ...],
) -> np.ndarray:
    """Ground force and torque (n, 3) fx, fy [N], tau [N m] on each robot over one physics step.

    The impulse each wheel would need to take its slip from `twist` to what is left after one
    step on a free robot (e^(-2 c dt / m) of the translation, e^(-2 c h^2 dt / J) of the yaw; c
    the slip damping, h half the track), limited to the wheel's share of the grip limit (a
    friction circle per wheel), as a force held over the step. Pymunk applies it before the
    joints are solved, so the pins share it with the payload. Unpowered wheels roll freely:
    lateral grip only.

    Args:
        heading: (n,) robot headings [rad].
        twist: (n, 3) robot twists vx, vy [m/s], omega [rad/s].
        v: (n,) commanded forward speeds [m/s]; omega: (n,) commanded yaw rates [rad/s].
        unpowered: (n,) robots whose wheels roll freely.
        tyres: `slip_tyres` of the robots (each entry a number or an (n,) array).
    """
    mass, moment, half_track, keep_v, keep_w, limit, dt = tyres
    cos, sin = np.cos(heading), np.sin(heading)
    vx, vy, w = twist[:, 0], twist[:, 1], twist[:, 2]
    forward = vx * cos + vy * sin
    lateral = vy * cos - vx * sin
    push = mass * (1.0 - keep_v) / 2.0  # per wheel
    half_forward = np.where(unpowered, 0.0, push * (v - forward))
    half_lateral = -push * lateral
    yaw = np.where(unpowered, 0.0, moment * (1.0 - keep_w) * (omega - w))
    split = yaw / (2.0 * half_track)
    left, right = half_forward - split, half_forward + split
    lateral_sq = half_lateral * half_lateral
    left_scale = np.minimum(1.0, limit / np.maximum(np.sqrt(left * left + lateral_sq), 1e-300))
    right_scale = np.minimum(1.0, limit / np.maximum(np.sqrt(right * right + lateral_sq), 1e-300))
    left, right = left * left_scale, right * right_scale
    along = (left + right) / dt
    across = half_lateral * (left_scale + right_scale) / dt
    out = np.empty_like(twist)
    out[:, 0] = along * cos - across * sin
    out[:, 1] = along * sin + across * cos
    out[:, 2] = half_track * (right - left) / dt
    return out


def slip_tyres(scenario: Scenario) -> tuple[float, ...]:
    """Constants of `slip_forces` for one robot of `scenario`: mass [kg], moment [kg m^2], half
    track [m], the slip kept after a free physics step (translation, yaw), the impulse limit
    per wheel [N s] and the physics step [s]."""
    robot = scenario.robot
    mass = robot.mass
    moment = pymunk.moment_for_box(mass, (robot.length, robot.width))
    half_track = robot.track / 2.0
    rate = 2.0 * scenario.slip_damping * scenario.dt
    keep_v = math.exp(-rate / mass)
    keep_w = math.exp(-rate * half_track * half_track / moment)
    limit = grip_limit(scenario) / 2.0 * scenario.dt
    return mass, moment, half_track, keep_v, keep_w, limit, scenario.dt
