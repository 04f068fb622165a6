"""From a centroid velocity to wheel commands, and the exact kinematic robot motion, as in the
authors' code (docs/design-notes.md, "Staged motion and the rotation threshold").

Each step has two phases, each a pivot and a move, every part lasting T seconds:

| part | who | motion |
|---|---|---|
| A: pivot | all robots, if the payload turn Δ_c exceeds the threshold | in place, to α_i ± π/2 |
| A: arc | every robot, same condition | circle of radius R_i about the centroid, angle Δ_c |
| B: pivot | every robot | in place, to the travel direction φ = atan2(u_y, u_x) |
| B: drive | every robot | straight, v = ‖u‖, so the centroid moves by exactly T·u |

Robots are differential drives with wheel angular speeds (u_L, u_R) (rad/s), wheel radius r and
track L: v = r (u_L + u_R) / 2, ω = r (u_R - u_L) / L. Everything is vectorised over robots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrcap_env.metrics.episode import CENTROID_ROTATION_THRESHOLD_RAD
from mrcap_env.scenario.config import RobotSpec

FloatArray = NDArray[np.float64]

PHASES = ("pivot_a", "arc_a", "pivot_b", "drive_b")
"""Order of the four parts of a step; keys of :attr:`StagedStep.wheel_speeds`."""

_MODE_TOL = 1e-5  # rad/s; wheel-speed tolerance of the code's translation / pivot tests
_ORTHO_TOL = 0.005  # rad; the code's "robot is tangent" tolerance
_STILL_SPEED = 1e-12  # m/s; below it the robots hold still (the code would turn toward φ = 0)
_ROBOT = RobotSpec()


@dataclass(frozen=True, kw_only=True)
class DriveParams:
    """Robot drive geometry and the payload-rotation threshold."""

    wheel_radius: float = _ROBOT.wheel_radius
    """Wheel radius r (m); TurtleBot3. The code used 0.0325; the centroid path does not change."""
    track: float = _ROBOT.track
    """Distance L between the wheels (m)."""
    rotation_threshold: float = CENTROID_ROTATION_THRESHOLD_RAD
    """Payload turns only when |Δ_c| exceeds this (rad; 10°)."""

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "track"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not (math.isfinite(self.rotation_threshold) and self.rotation_threshold >= 0.0):
            raise ValueError(f"rotation_threshold must be >= 0, got {self.rotation_threshold!r}")


class StagedStep(NamedTuple):
    """Result of :func:`staged_step`.

    Attributes:
        poses: Robot poses (I, 3) after the step: x, y (m), heading in [0, 2π) (rad).
        wheel_speeds: Per part of :data:`PHASES`, (I, 2) wheel speeds (u_L, u_R), rad/s.
        rotated: Whether the formation turned (phase A ran), i.e. |Δ_c| > threshold.
    """

    poses: FloatArray
    wheel_speeds: dict[str, FloatArray]
    rotated: bool


def wrap_2pi(angle: ArrayLike) -> FloatArray:
    """Angle(s) mapped into [0, 2π), rad."""
    wrapped = np.mod(angle, 2.0 * np.pi)
    return np.where(wrapped >= 2.0 * np.pi, 0.0, wrapped)


def shortest_turn(target: ArrayLike, current: ArrayLike) -> FloatArray:
    """Signed shortest rotation from ``current`` to ``target`` in (-π, π]; a half turn is CCW."""
    ccw = wrap_2pi(np.subtract(target, current))
    return np.where(ccw <= np.pi, ccw, ccw - 2.0 * np.pi)


def advance(
    poses: FloatArray, wheel_speeds: FloatArray, duration: float, drive: DriveParams
) -> FloatArray:
    """Exact motion of every robot under constant wheel speeds: straight, pivot or arc.

    Args:
        poses: Robot poses (I, 3), m and rad.
        wheel_speeds: (I, 2) wheel speeds (u_L, u_R), rad/s.
        duration: Time the speeds are held, s.
        drive: Wheel radius and track.

    Returns:
        New poses (I, 3), headings in [0, 2π). Per robot: a straight line if
        |u_L - u_R| < 1e-5, an in-place pivot if |u_L + u_R| < 1e-5, else a circular arc.
    """
    r, L = drive.wheel_radius, drive.track
    u_left, u_right = wheel_speeds[:, 0], wheel_speeds[:, 1]
    x, y, theta = poses[:, 0], poses[:, 1], poses[:, 2]
    turn = r * (u_right - u_left) / L * duration
    straight = np.abs(u_left - u_right) < _MODE_TOL
    pivot = ~straight & (np.abs(u_left + u_right) < _MODE_TOL)
    arc = ~straight & ~pivot

    distance = np.where(straight, r * (u_left + u_right) / 2.0 * duration, 0.0)
    new_x = x + distance * np.cos(theta)
    new_y = y + distance * np.sin(theta)
    # Arc: rotate about the instantaneous centre q = p + ρ (-sin θ, cos θ) by the turn angle.
    denominator = np.where(arc, u_right - u_left, 1.0)
    rho = np.where(arc, L / 2.0 * (u_left + u_right) / denominator, 0.0)
    qx, qy = x - rho * np.sin(theta), y + rho * np.cos(theta)
    c, s = np.cos(turn), np.sin(turn)
    arc_x = qx + c * (x - qx) - s * (y - qy)
    arc_y = qy + s * (x - qx) + c * (y - qy)
    new_x = np.where(arc, arc_x, new_x)
    new_y = np.where(arc, arc_y, new_y)
    return np.column_stack([new_x, new_y, wrap_2pi(theta + turn)])


def _turn_in_place(
    poses: FloatArray, wheel_speeds: FloatArray, duration: float, drive: DriveParams
) -> FloatArray:
    """`advance` for wheel speeds with u_L + u_R = 0 exactly (a pivot, or no motion)."""
    u_left, u_right = wheel_speeds[:, 0], wheel_speeds[:, 1]
    turn = drive.wheel_radius * (u_right - u_left) / drive.track * duration
    out = poses.copy()
    out[:, 2] = wrap_2pi(poses[:, 2] + turn)
    return out


def _drive_straight(poses: FloatArray, wheel_speed: float, duration: float,
                    drive: DriveParams) -> FloatArray:  # fmt: skip
    """`advance` for equal wheel speeds ``wheel_speed`` on every robot (a straight drive)."""
    distance = drive.wheel_radius * (wheel_speed + wheel_speed) / 2.0 * duration
    theta = poses[:, 2]
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + distance * np.cos(theta)
    out[:, 1] = poses[:, 1] + distance * np.sin(theta)
    out[:, 2] = wrap_2pi(theta + 0.0)
    return out


def _pivot_speeds(turn: FloatArray, T: float, drive: DriveParams) -> FloatArray:
    right = turn * drive.track / (2.0 * drive.wheel_radius * T)
    return np.column_stack([-right, right])


def _arc_speeds(
    poses: FloatArray, bearing: FloatArray, radius: FloatArray, turn: float, T: float,
    drive: DriveParams,
) -> FloatArray:  # fmt: skip
    """Wheel speeds that carry each tangent robot on its circle about the centroid by ``turn``."""
    direction = 1.0 if turn > 0.0 else -1.0
    relative = wrap_2pi(poses[:, 2] - bearing)
    ortho = np.where(
        np.abs(relative - np.pi / 2.0) < _ORTHO_TOL,
        1.0,
        np.where(np.abs(relative - 3.0 * np.pi / 2.0) < _ORTHO_TOL, -1.0, 0.0),
    )
    sign = np.where(ortho == direction, 1.0, -1.0)
    inner, outer = radius - drive.track / 2.0, radius + drive.track / 2.0
    span_left = np.where(ortho == 1.0, inner, outer)
    span_right = np.where(ortho == 1.0, outer, inner)
    rate = abs(turn) / T
    return np.column_stack([span_left, span_right]) * (sign * rate / drive.wheel_radius)[:, None]


def staged_step(
    robot_poses: ArrayLike,
    centroid_pose: ArrayLike,
    u_xy: ArrayLike,
    T: float,
    drive: DriveParams | None = None,
) -> StagedStep:
    """Execute one centroid velocity through the paper's pivot/arc/pivot/drive pipeline.

    Args:
        robot_poses: Robot poses (I, 3), m and rad.
        centroid_pose: Centroid pose (3,): position (m) and payload heading θ_c (rad).
        u_xy: World-frame centroid velocity (2,), m/s.
        T: Duration of each of the four parts, s.
        drive: Wheel radius, track and rotation threshold (defaults: :class:`DriveParams`).

    Returns:
        The robot poses after the step, the wheel speeds of each part and whether the formation
        turned. The formation stays rigid; the centroid moves by T·u and turns by Δ_c only when
        |Δ_c| > threshold, where Δ_c is the shortest turn from θ_c to φ.
    """
    drive = drive or DriveParams()
    poses = np.array(robot_poses, dtype=float).reshape(-1, 3)
    centroid = np.asarray(centroid_pose, dtype=float)
    velocity = np.asarray(u_xy, dtype=float)[:2]
    speed = float(np.hypot(*velocity))
    zeros = np.zeros((len(poses), 2))
    wheel = dict.fromkeys(PHASES, zeros)
    if speed < _STILL_SPEED:
        return StagedStep(poses, wheel, False)

    heading = math.atan2(velocity[1], velocity[0])
    payload_turn = float(shortest_turn(heading, centroid[2]))
    rotated = abs(payload_turn) > drive.rotation_threshold
    if rotated:
        # Phase A: pivot to the tangent of the circle about the centroid, then arc by Δ_c.
        offsets = poses[:, :2] - centroid[:2]
        bearing = wrap_2pi(np.arctan2(offsets[:, 1], offsets[:, 0]))
        tangent = bearing + math.copysign(np.pi / 2.0, payload_turn)
        wheel["pivot_a"] = _pivot_speeds(shortest_turn(tangent, poses[:, 2]), T, drive)
        poses = _turn_in_place(poses, wheel["pivot_a"], T, drive)
        radius = np.hypot(offsets[:, 0], offsets[:, 1])
        wheel["arc_a"] = _arc_speeds(poses, bearing, radius, payload_turn, T, drive)
        poses = advance(poses, wheel["arc_a"], T, drive)
    # Phase B: pivot to the travel direction, then drive straight at ‖u‖.
    # Pivots have u_L + u_R = 0 and the drive u_L = u_R exactly, so `advance` reduces to the
    # in-place turn and the straight line (the same arithmetic, fewer array operations).
    wheel["pivot_b"] = _pivot_speeds(shortest_turn(heading, poses[:, 2]), T, drive)
    poses = _turn_in_place(poses, wheel["pivot_b"], T, drive)
    wheel_speed = speed / drive.wheel_radius
    wheel["drive_b"] = np.full((len(poses), 2), wheel_speed)
    poses = _drive_straight(poses, wheel_speed, T, drive)
    return StagedStep(poses, wheel, rotated)


def formation_offsets(formation: ArrayLike) -> FloatArray:
    """Robot offsets (I, 2) in the payload frame (m) from rows (R_i (m), ψ_i (rad))."""
    polar = np.asarray(formation, dtype=float).reshape(-1, 2)
    return polar[:, :1] * np.column_stack([np.cos(polar[:, 1]), np.sin(polar[:, 1])])


def place_robots(centroid_pose: ArrayLike, offsets: FloatArray) -> FloatArray:
    """Robot poses (I, 3) at centroid ∘ offset, each with the centroid heading, as
    the code starts them."""
    x, y, theta = np.asarray(centroid_pose, dtype=float)
    c, s = math.cos(theta), math.sin(theta)
    world = offsets @ np.array([[c, s], [-s, c]]) + (x, y)
    return np.column_stack([world, np.full(len(offsets), float(wrap_2pi(theta)))])


def centroid_from_robots(
    robot_poses_xy: ArrayLike,
    formation_offsets: ArrayLike,
    alive: ArrayLike | None = None,
    fallback_heading: float = 0.0,
) -> FloatArray:
    """Least-squares rigid fit of the formation onto the robots: the centroid pose.

    Finds θ and t minimising Σ_i ‖Rot(θ) q_i + t - p_i‖² over the alive robots (2-D Kabsch), so it
    holds for any formation and any subset, unlike the code's 2-robot reconstruction.

    Args:
        robot_poses_xy: Robot positions (I, 2) or poses (I, 3), m.
        formation_offsets: Offsets q_i (I, 2) in the payload frame, m.
        alive: Optional boolean mask (I,) of robots to use.
        fallback_heading: Heading used when the rotation is undetermined (one robot, or all alive
            offsets equal), rad.

    Returns:
        Centroid pose (3,): x, y (m) and heading in [0, 2π) (rad).
    """
    points = np.asarray(robot_poses_xy, dtype=float)[:, :2]
    offsets = np.asarray(formation_offsets, dtype=float)
    if alive is not None:
        mask = np.asarray(alive, dtype=bool)
        points, offsets = points[mask], offsets[mask]
    if len(points) == 0:
        raise ValueError("centroid_from_robots needs at least one alive robot")
    p_mean, q_mean = points.mean(axis=0), offsets.mean(axis=0)
    h = (offsets - q_mean).T @ (points - p_mean)
    sin_part, cos_part = h[0, 1] - h[1, 0], h[0, 0] + h[1, 1]
    scale = float(np.sum((offsets - q_mean) ** 2))
    if math.hypot(sin_part, cos_part) <= 1e-12 * scale:
        theta = fallback_heading
    else:
        theta = math.atan2(sin_part, cos_part)
    c, s = math.cos(theta), math.sin(theta)
    position = p_mean - np.array([c * q_mean[0] - s * q_mean[1], s * q_mean[0] + c * q_mean[1]])
    return np.array([position[0], position[1], float(wrap_2pi(theta))])
