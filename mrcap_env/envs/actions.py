"""Normalised actions to wheel speeds for B teams: the one conversion of the single env
(`TransportEnv`, a batch of one) and the vector env (`TransportVectorEnv`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mrcap_env import kinematics
from mrcap_env.scenario.config import Scenario

ACTION_MODES = ("wheels", "twist")


class WheelCommands:
    """Turns (B, A) normalised actions of one action mode into (B, I, 2) wheel speeds [rad/s].

    `"wheels"`: each robot's left and right wheel speed over the wheel speed limit.
    `"twist"`: the payload's vx, vy (world axes) and yaw rate over `Scenario.twist_limits`,
    turned into wheel speeds by each robot's tracking controller
    (`kinematics.track_point_velocity`) from the poses the last observation showed.

    Args:
        scenarios: One scenario per team (the same number of robots).
        action_mode: One of `ACTION_MODES`.
    """

    def __init__(self, scenarios: Sequence[Scenario], action_mode: str) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r}: must be one of {ACTION_MODES}")
        self.action_mode = action_mode
        self.n_robots = n = scenarios[0].n_robots
        self.wheel_limit = np.array([s.robot.max_wheel_speed for s in scenarios], dtype=float)
        """(B,) wheel speed limits [rad/s]."""
        self.twist_scale = np.stack([s.twist_limits for s in scenarios])
        """(B, 3) the twist an action of ones asks for [m/s, m/s, rad/s]."""
        self.offsets = np.stack([s.formation_offsets for s in scenarios])
        """(B, I, 2) attachment points in the payload frame [m]."""
        self._slot_radius = np.repeat([s.robot.wheel_radius for s in scenarios], n).astype(float)
        self._slot_track = np.repeat([s.robot.track for s in scenarios], n).astype(float)
        self._slot_limit = np.repeat(self.wheel_limit, n)[:, None]

    def __call__(self, actions: np.ndarray, seen: Any = None) -> np.ndarray:
        """Wheel speeds (B, I, 2) [rad/s] for actions (B, A) in [-1, 1].

        Args:
            actions: The teams' normalised actions.
            seen: What the teams' last observations showed (a `BatchState`, or any object with
                its (B, 3) `payload_pose` and (B, I, 3) `robot_poses`); needed in twist mode.
        """
        n = self.n_robots
        if self.action_mode == "wheels":
            return actions.reshape(-1, n, 2) * self.wheel_limit[:, None, None]
        twist = actions * self.twist_scale
        heading = seen.payload_pose[:, 2]
        c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
        offsets = self.offsets
        arm_x = offsets[..., 0] * c - offsets[..., 1] * s
        arm_y = offsets[..., 0] * s + offsets[..., 1] * c
        velocities = np.stack(
            [twist[:, :1] - twist[:, 2:3] * arm_y, twist[:, 1:2] + twist[:, 2:3] * arm_x], axis=-1
        )
        headings = seen.robot_poses[..., 2].reshape(-1)
        if not np.isfinite(headings).all():  # a detached robot's heading is NaN
            headings = np.nan_to_num(headings)
        # Every robot of every team in one call: the conversion is elementwise per robot.
        wheels = kinematics.track_point_velocity(
            headings,
            velocities.reshape(-1, 2),
            np.repeat(twist[:, 2], n),
            self._slot_radius,
            self._slot_track,
            self._slot_limit,
        )
        return wheels.reshape(len(actions), n, 2)
