"""Differential-drive and rigid-formation kinematics (pure NumPy, shared by envs and policies).

Wheel speeds are angular [rad/s]; (v, omega) are a robot's forward speed [m/s] and yaw rate
[rad/s]; a payload twist is (vx, vy) in the world frame [m/s] and omega [rad/s].
"""

from __future__ import annotations

import numpy as np

TRACKING_HEADING_GAIN = 3.0
"""Heading feedback of `track_point_velocity` [1/s]."""
TRACKING_MIN_SPEED = 1e-3
"""Below this target speed `track_point_velocity` stops steering [m/s]."""
PIVOT_GAIN = 2.0
"""Heading feedback of `pivot_wheels` [1/s]."""


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Map angles to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def wheels_to_unicycle(
    wheels: np.ndarray, wheel_radius: float, track: float
) -> tuple[np.ndarray, np.ndarray]:
    """(I, 2) left/right wheel speeds [rad/s] -> forward speed v [m/s], yaw rate omega [rad/s]."""
    left, right = wheels[..., 0], wheels[..., 1]
    return wheel_radius * (left + right) / 2.0, wheel_radius * (right - left) / track


def unicycle_to_wheels(
    v: np.ndarray, omega: np.ndarray, wheel_radius: float, track: float
) -> np.ndarray:
    """Forward speed v [m/s] and yaw rate omega [rad/s] -> (..., 2) wheel speeds [rad/s]."""
    left = (v - omega * track / 2.0) / wheel_radius
    right = (v + omega * track / 2.0) / wheel_radius
    return np.stack([left, right], axis=-1)


def saturate_wheels(wheels: np.ndarray, limit: float) -> np.ndarray:
    """Scale each robot's wheel pair down so neither exceeds `limit`, keeping the curvature."""
    peak = np.abs(wheels).max(axis=-1, keepdims=True)
    return wheels * np.minimum(1.0, limit / np.maximum(peak, 1e-12))


def attachment_points(payload_pose: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """World positions (I, 2) [m] of payload-frame offsets (I, 2) at payload pose (3,)."""
    c, s = np.cos(payload_pose[2]), np.sin(payload_pose[2])
    rot = np.array([[c, -s], [s, c]])
    return payload_pose[:2] + offsets @ rot.T


def attachment_velocities(
    payload_heading: float, twist: np.ndarray, offsets: np.ndarray
) -> np.ndarray:
    """World velocities (I, 2) [m/s] of payload-frame offsets under a payload twist (3,)."""
    c, s = np.cos(payload_heading), np.sin(payload_heading)
    arm = offsets @ np.array([[c, -s], [s, c]]).T
    return twist[:2] + twist[2] * np.stack([-arm[:, 1], arm[:, 0]], axis=1)


def track_point_velocity(
    headings: np.ndarray,
    velocities: np.ndarray,
    yaw_rate_ff: float | np.ndarray,
    wheel_radius: float,
    track: float,
    max_wheel_speed: float,
    heading_gain: float = TRACKING_HEADING_GAIN,
    min_speed: float = TRACKING_MIN_SPEED,
) -> np.ndarray:
    """Wheel speeds (I, 2) [rad/s] that move each robot's centre at a world velocity (I, 2).

    The robot turns toward the velocity direction (or its opposite, driving backwards,
    whichever is nearer) with a proportional heading loop, and drives at the projection of the
    velocity on its heading: the Eq. 4-5 reduction from a payload twist to the wheels, with
    feedback instead of stop-and-pivot. `yaw_rate_ff` [rad/s] is added as feedforward.
    """
    speed = np.linalg.norm(velocities, axis=1)
    direction = np.arctan2(velocities[:, 1], velocities[:, 0])
    error = wrap_angle(direction - headings)
    backwards = np.abs(error) > np.pi / 2
    error = np.where(backwards, wrap_angle(error + np.pi), error)
    error = np.where(speed > min_speed, error, 0.0)
    forward = velocities[:, 0] * np.cos(headings) + velocities[:, 1] * np.sin(headings)
    omega = heading_gain * error + yaw_rate_ff
    wheels = unicycle_to_wheels(forward, omega, wheel_radius, track)
    return saturate_wheels(wheels, max_wheel_speed)


def pivot_wheels(
    headings: np.ndarray,
    targets: np.ndarray,
    wheel_radius: float,
    track: float,
    max_wheel_speed: float,
    gain: float = PIVOT_GAIN,
) -> np.ndarray:
    """Wheel speeds (I, 2) [rad/s] that turn each robot in place toward a target heading [rad]."""
    omega = gain * wrap_angle(targets - headings)
    wheels = unicycle_to_wheels(np.zeros_like(omega), omega, wheel_radius, track)
    return saturate_wheels(wheels, max_wheel_speed)
