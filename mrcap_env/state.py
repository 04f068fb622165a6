"""A snapshot of the world, the only view of the physics that the rest of the code gets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WorldState:
    """Everything measured after a physics step (world frame, SI units)."""

    time: float
    """Sim time [s]."""
    payload_pose: np.ndarray
    """(3,) payload centroid x [m], y [m], heading [rad]."""
    payload_twist: np.ndarray
    """(3,) payload vx, vy [m/s] and yaw rate [rad/s]."""
    robot_poses: np.ndarray
    """(I, 3) robot centre x, y [m] and heading [rad]."""
    robot_wheels: np.ndarray
    """(I, 2) measured left/right wheel speeds [rad/s] (from the body's motion)."""
    robot_commands: np.ndarray
    """(I, 2) wheel speeds the drives were set to after clipping and rate limits [rad/s]."""
    robot_alive: np.ndarray
    """(I,) True while the robot is attached and powered."""
    lateral_speed: np.ndarray
    """(I,) sideways slip speed of each robot [m/s]."""
    joint_force: np.ndarray
    """(I,) reaction force in each payload pivot joint [N] (0 when detached)."""
    joint_error: np.ndarray
    """(I,) distance between each robot centre and its attachment point [m]."""
    clearance: float
    """Smallest distance from any body (payload, robots) to any obstacle [m]."""
    contact: bool
    """True if any body touches an obstacle."""
