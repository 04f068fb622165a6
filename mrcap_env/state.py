"""Snapshots of the world, the only view of the physics that the rest of the code gets: one
team (`WorldState`) or B teams stacked (`BatchState`)."""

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

    def batch(self) -> BatchState:
        """This state as the one team of a `BatchState` (views, no copies)."""
        return BatchState(
            time=np.array([self.time]),
            payload_pose=self.payload_pose[None],
            payload_twist=self.payload_twist[None],
            robot_poses=self.robot_poses[None],
            robot_wheels=self.robot_wheels[None],
            robot_commands=self.robot_commands[None],
            robot_alive=self.robot_alive[None],
            lateral_speed=self.lateral_speed[None],
            joint_force=self.joint_force[None],
            joint_error=self.joint_error[None],
            clearance=np.array([self.clearance]),
            contact=np.array([self.contact]),
        )


@dataclass(frozen=True)
class BatchState:
    """`WorldState` of B teams, stacked (teams first, each team's own frame, SI units).

    The envs' observations, rewards, terminations and infos are computed on this form; the
    single env passes its `WorldState` as a batch of one (`WorldState.batch`).
    """

    time: np.ndarray
    """(B,) sim time [s]."""
    payload_pose: np.ndarray
    """(B, 3) payload centroid x, y [m], heading [rad]."""
    payload_twist: np.ndarray
    """(B, 3) payload vx, vy [m/s], yaw rate [rad/s]."""
    robot_poses: np.ndarray
    """(B, I, 3) robot centre x, y [m] and heading [rad]; NaN when detached."""
    robot_wheels: np.ndarray
    """(B, I, 2) measured wheel speeds [rad/s]."""
    robot_commands: np.ndarray
    """(B, I, 2) commanded wheel speeds after clipping and rate limits [rad/s]."""
    robot_alive: np.ndarray
    """(B, I) True while attached and powered."""
    lateral_speed: np.ndarray
    """(B, I) sideways slip speed [m/s]."""
    joint_force: np.ndarray
    """(B, I) peak payload-joint force over the last control period [N]."""
    joint_error: np.ndarray
    """(B, I) robot centre to attachment point distance [m]."""
    clearance: np.ndarray
    """(B,) smallest body-obstacle distance [m] (inf without obstacles)."""
    contact: np.ndarray
    """(B,) True where any body touches an obstacle."""

    def team(self, b: int) -> WorldState:
        """Team b's state as the single-team `WorldState` (copies)."""
        return WorldState(
            time=float(self.time[b]),
            payload_pose=self.payload_pose[b].copy(),
            payload_twist=self.payload_twist[b].copy(),
            robot_poses=self.robot_poses[b].copy(),
            robot_wheels=self.robot_wheels[b].copy(),
            robot_commands=self.robot_commands[b].copy(),
            robot_alive=self.robot_alive[b].copy(),
            lateral_speed=self.lateral_speed[b].copy(),
            joint_force=self.joint_force[b].copy(),
            joint_error=self.joint_error[b].copy(),
            clearance=float(self.clearance[b]),
            contact=bool(self.contact[b]),
        )
