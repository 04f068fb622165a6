"""Tests of the staged pivot/arc/pivot/drive pipeline and the rigid centroid fit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrcap_env.metrics.episode import CENTROID_ROTATION_THRESHOLD_RAD, ROTATION_THRESHOLD_DEG
from mrcap_env.scenario.config import RobotSpec
from policies.kinematic.pure_simulation import square_formation
from policies.kinematic.staged_motion import (
    PHASES,
    DriveParams,
    advance,
    centroid_from_robots,
    formation_offsets,
    place_robots,
    shortest_turn,
    staged_step,
    wrap_2pi,
)

DRIVE = DriveParams()
T = 8.0


def pairwise_distances(poses: np.ndarray) -> np.ndarray:
    xy = poses[:, :2]
    return np.linalg.norm(xy[:, None] - xy[None], axis=-1)


def angle_error(a, b) -> np.ndarray:
    return np.abs(shortest_turn(a, b))


def test_shortest_turn_half_turn_is_ccw():
    assert shortest_turn(np.pi, 0.0) == pytest.approx(np.pi)
    assert shortest_turn(-0.1, 0.1) == pytest.approx(-0.2)
    assert wrap_2pi(-1e-18) == 0.0 and 0.0 <= wrap_2pi(-np.pi / 2) < 2 * np.pi


def test_advance_modes_are_exact():
    r, L = DRIVE.wheel_radius, DRIVE.track
    poses = np.array([[0.0, 0.0, 0.3], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])
    wheels = np.array([[2.0, 2.0], [-1.5, 1.5], [1.0, 3.0]])  # straight, pivot, arc
    new = advance(poses, wheels, 2.0, DRIVE)
    np.testing.assert_allclose(new[0], [2 * r * 2 * math.cos(0.3), 2 * r * 2 * math.sin(0.3), 0.3])
    np.testing.assert_allclose(new[1], [1.0, 1.0, 1.0 + r * 3.0 / L * 2.0])
    rho, turn = L / 2 * 4.0 / 2.0, r * 2.0 / L * 2.0  # signed radius, arc angle
    np.testing.assert_allclose(new[2], [rho * math.sin(turn), rho * (1 - math.cos(turn)), turn])


@pytest.mark.parametrize("count", [4, 128])
def test_straight_step_translates_by_T_u(count):
    offsets = formation_offsets(square_formation(count))
    centroid = np.array([-2.0, 0.0, 0.0])
    robots = place_robots(centroid, offsets)
    u = np.array([0.05625, 0.005])  # 5.1° off the payload heading: below the 10° threshold
    step = staged_step(robots, centroid, u, T, DRIVE)
    assert not step.rotated
    np.testing.assert_allclose(step.poses[:, :2], robots[:, :2] + T * u, atol=1e-14)
    np.testing.assert_allclose(angle_error(step.poses[:, 2], math.atan2(u[1], u[0])), 0, atol=1e-14)
    np.testing.assert_array_equal(step.wheel_speeds["pivot_a"], 0.0)
    np.testing.assert_allclose(step.wheel_speeds["drive_b"], np.hypot(*u) / DRIVE.wheel_radius)
    fit = centroid_from_robots(step.poses, offsets)
    np.testing.assert_allclose(fit, [*(centroid[:2] + T * u), 0.0], atol=1e-12)


@pytest.mark.parametrize("heading_deg", [30.0, -100.0, 179.0, 180.0])
def test_turning_step_rotates_the_rigid_formation(heading_deg):
    offsets = formation_offsets(square_formation(4))
    centroid = np.array([1.0, -0.5, 0.2])
    robots = place_robots(centroid, offsets)
    heading = math.radians(heading_deg)
    u = 0.05 * np.array([math.cos(heading), math.sin(heading)])
    step = staged_step(robots, centroid, u, T, DRIVE)
    assert step.rotated
    np.testing.assert_allclose(
        pairwise_distances(step.poses), pairwise_distances(robots), atol=1e-12
    )
    fit = centroid_from_robots(step.poses, offsets)
    np.testing.assert_allclose(fit[:2], centroid[:2] + T * u, atol=1e-12)
    assert angle_error(fit[2], heading) < 1e-12  # the payload now faces the travel direction
    assert set(step.wheel_speeds) == set(PHASES)


def test_arc_wheel_speeds_follow_the_circle_about_the_centroid():
    offsets = formation_offsets(square_formation(4))
    centroid = np.zeros(3)
    robots = place_robots(centroid, offsets)
    step = staged_step(robots, centroid, (0.0, 0.05), T, DRIVE)  # +90°: CCW
    u_left, u_right = step.wheel_speeds["arc_a"].T
    r, L = DRIVE.wheel_radius, DRIVE.track
    omega = (math.pi / 2) / T
    np.testing.assert_allclose(r * (u_left + u_right) / 2, 0.6 * omega)  # v = R |ω|
    np.testing.assert_allclose(r * (u_right - u_left) / L, omega)
    pivot = step.wheel_speeds["pivot_a"]
    np.testing.assert_allclose(pivot[:, 0], -pivot[:, 1])


def test_zero_velocity_holds_still():
    robots = place_robots((0.0, 0.0, 1.0), formation_offsets(square_formation(4)))
    step = staged_step(robots, (0.0, 0.0, 1.0), (0.0, 0.0), T, DRIVE)
    np.testing.assert_array_equal(step.poses, robots)
    assert not step.rotated


def test_centroid_fit_any_formation_and_alive_subset():
    rng = np.random.default_rng(7)
    offsets = rng.uniform(-1.0, 1.0, (9, 2))
    pose = np.array([3.0, -2.0, 4.0])
    robots = place_robots(pose, offsets)
    np.testing.assert_allclose(centroid_from_robots(robots, offsets), pose, atol=1e-12)
    alive = np.array([1, 0, 0, 1, 0, 1, 0, 0, 0], dtype=bool)
    np.testing.assert_allclose(centroid_from_robots(robots, offsets, alive), pose, atol=1e-12)


def test_centroid_fit_single_robot_uses_the_fallback_heading():
    offsets = formation_offsets(square_formation(4))
    robots = place_robots((1.0, 2.0, 0.5), offsets)
    alive = np.array([False, False, True, False])
    fit = centroid_from_robots(robots, offsets, alive, fallback_heading=0.5)
    np.testing.assert_allclose(fit, [1.0, 2.0, 0.5], atol=1e-12)


def test_drive_params_validation():
    with pytest.raises(ValueError, match="wheel_radius"):
        DriveParams(wheel_radius=0.0)


def test_drive_defaults_are_the_robot_model_and_the_codes_threshold() -> None:
    drive, robot = DriveParams(), RobotSpec()
    assert (drive.wheel_radius, drive.track) == (robot.wheel_radius, robot.track)
    assert drive.rotation_threshold == CENTROID_ROTATION_THRESHOLD_RAD
    # The authors' code writes 10° as 0.17453 rad; the rotation counts depend on that literal.
    assert CENTROID_ROTATION_THRESHOLD_RAD == 0.17453
    assert math.radians(ROTATION_THRESHOLD_DEG) != CENTROID_ROTATION_THRESHOLD_RAD
