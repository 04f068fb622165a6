"""The pure kinematic simulation reproduces a re-simulation of the authors' code (its numbers:
docs/design-notes.md, "Re-simulation targets")."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from policies.kinematic.pure_simulation import (
    EXP1,
    EXP2,
    KinematicResult,
    simulate,
    square_formation,
)
from policies.planning.params import FactorGraphParams

DEFAULTS = FactorGraphParams()
SQUARE = square_formation(4)
TOL = 1e-3  # the re-simulation's figures are given to about ±1e-3


def centroid_xy(result: KinematicResult) -> np.ndarray:
    return result.centroid_poses[:, :2]


def average_deviation(result: KinematicResult) -> float:
    return float(np.mean(np.linalg.norm(result.reference_xy - centroid_xy(result), axis=1)))


def path_length(result: KinematicResult) -> float:
    return float(np.sum(np.linalg.norm(np.diff(centroid_xy(result), axis=0), axis=1)))


def goal_distance(result: KinematicResult) -> float:
    return float(np.linalg.norm(centroid_xy(result)[-1] - result.reference_xy[-1]))


def clearance(result: KinematicResult, obstacles) -> float:
    gaps = centroid_xy(result)[:, None] - np.asarray(obstacles)[None]
    return float(np.linalg.norm(gaps, axis=-1).min())


def run_exp1(params: FactorGraphParams = DEFAULTS, formation=SQUARE) -> KinematicResult:
    return simulate(EXP1.start, EXP1.goal, EXP1.obstacles, formation, params)


@pytest.fixture(scope="module")
def exp1() -> KinematicResult:
    return run_exp1()


def test_exp1_metrics(exp1):
    assert average_deviation(exp1) == pytest.approx(0.0627, abs=TOL)
    assert path_length(exp1) == pytest.approx(9.438, abs=TOL)
    assert goal_distance(exp1) < 1e-3
    assert clearance(exp1, EXP1.obstacles) == pytest.approx(0.503, abs=TOL)
    assert clearance(exp1, EXP1.obstacles) >= DEFAULTS.system_radius
    assert exp1.formation_rotations == 8


def test_exp1_lm_effort_and_real_y(exp1):
    assert list(exp1.lm_iterations) == [2] + [1] * 19
    assert set(exp1.statuses) == {"ok"}
    expected_y = [0, 0, 0, 0, 0, -0.001, -0.025, -0.293, -0.007, 0.334, 0.096, 0.016, 0.023,
                  0.004, -0.005, -0.050, -0.264, -0.056, -0.008, -0.001, 0]  # fmt: skip
    np.testing.assert_allclose(exp1.centroid_poses[:, 1], expected_y, atol=1e-3)


def test_exp1_executes_exactly_T_u_and_stays_rigid(exp1):
    steps = np.diff(centroid_xy(exp1), axis=0)
    np.testing.assert_allclose(steps, DEFAULTS.Ts * exp1.controls_xy, atol=1e-12)
    xy = exp1.robot_poses[..., :2]
    spans = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1)
    np.testing.assert_allclose(spans, np.broadcast_to(spans[0], spans.shape), atol=1e-12)


def test_exp1_n10_is_not_obstacle_free():
    result = run_exp1(dataclasses.replace(DEFAULTS, N=10))
    assert clearance(result, EXP1.obstacles) == pytest.approx(0.447, abs=TOL)
    assert clearance(result, EXP1.obstacles) < DEFAULTS.system_radius


def test_exp1_paper_table2_matches_the_code_default():
    result = run_exp1(FactorGraphParams.paper_table2())
    assert average_deviation(result) == pytest.approx(0.0627, abs=TOL)
    assert path_length(result) == pytest.approx(9.437, abs=TOL)
    assert goal_distance(result) == pytest.approx(9.2e-4, abs=1e-4)  # terminal σ = 0.316 m


def test_no_obstacles_follows_the_reference_exactly():
    result = simulate(EXP1.start, EXP1.goal, None, SQUARE)
    assert average_deviation(result) == pytest.approx(0.0, abs=1e-12)
    assert path_length(result) == pytest.approx(9.0, abs=1e-12)
    assert set(result.statuses) == {"early_exit"} and result.formation_rotations == 0


def test_disturbance_is_recovered_within_one_step():
    result = simulate(EXP1.start, EXP1.goal, None, SQUARE, disturbance=(3, 0.0, 0.4))
    y = result.centroid_poses[:, 1]
    assert y[4] == pytest.approx(0.400, abs=TOL)
    assert y[5] == pytest.approx(0.006, abs=TOL)
    np.testing.assert_allclose(y[6:], 0.0, atol=TOL)
    assert average_deviation(result) == pytest.approx(0.0195, abs=TOL)
    assert path_length(result) == pytest.approx(9.300, abs=TOL)
    assert result.formation_rotations == 2


def test_exp2_without_obstacles():
    result = simulate(EXP2.start, EXP2.goal, EXP2.obstacles, SQUARE)
    assert path_length(result) == pytest.approx(5.831, abs=TOL)
    assert average_deviation(result) == pytest.approx(0.0, abs=1e-12)
    assert result.formation_rotations == 1
    assert np.degrees(result.centroid_poses[1, 2]) == pytest.approx(30.96, abs=0.01)


@pytest.mark.parametrize(
    "formation",
    [square_formation(128), np.column_stack([np.full(128, 0.6), np.arange(128) * np.pi / 64])],
    ids=["stacked_square", "ring"],
)
def test_128_robots_give_the_same_centroid_path(exp1, formation):
    result = run_exp1(formation=formation)
    np.testing.assert_allclose(centroid_xy(result), centroid_xy(exp1), atol=1e-9)
    assert result.formation_rotations == exp1.formation_rotations


def _rotated_scenario(angle: float, shift: np.ndarray):
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])

    def move(points) -> np.ndarray:
        return np.asarray(points, dtype=float) @ rotation.T + shift

    start = np.append(move(EXP1.start[:2]), angle)
    return move, simulate(start, move(EXP1.goal), move(EXP1.obstacles), SQUARE)


def _assert_rigidly_moved(exp1: KinematicResult, angle: float, shift: np.ndarray) -> None:
    move, result = _rotated_scenario(angle, shift)
    np.testing.assert_allclose(centroid_xy(result), move(centroid_xy(exp1)), atol=1e-9)
    turn = np.angle(np.exp(1j * (result.centroid_poses[:, 2] - exp1.centroid_poses[:, 2] - angle)))
    np.testing.assert_allclose(turn, 0.0, atol=1e-9)
    assert average_deviation(result) == pytest.approx(average_deviation(exp1), abs=1e-9)
    assert path_length(result) == pytest.approx(path_length(exp1), abs=1e-9)
    assert result.formation_rotations == exp1.formation_rotations
    assert list(result.lm_iterations) == list(exp1.lm_iterations)


@pytest.mark.parametrize("heading_deg", [30.0, 90.0, 180.0])
def test_exp1_rotated_start_heading(exp1, heading_deg):
    _assert_rigidly_moved(exp1, np.radians(heading_deg), np.zeros(2))


@settings(max_examples=max(2, settings.default.max_examples // 6))  # Exp 1 runs per example
@given(
    angle=st.floats(-np.pi, np.pi),
    dx=st.floats(-10.0, 10.0),
    dy=st.floats(-10.0, 10.0),
)
def test_exp1_is_equivariant_under_rigid_transforms(exp1, angle, dx, dy):
    _assert_rigidly_moved(exp1, angle, np.array([dx, dy]))


def test_reverse_exp1_reference_gating_collides():
    result = simulate((*EXP1.goal, np.pi), EXP1.start[:2], EXP1.obstacles, SQUARE)
    gaps = np.linalg.norm(centroid_xy(result) - (5.0, 0.4), axis=1)
    assert gaps.min() == pytest.approx(0.456, abs=TOL)
    assert clearance(result, EXP1.obstacles) < DEFAULTS.system_radius


def test_reverse_exp1_symmetric_gating_is_obstacle_free():
    params = dataclasses.replace(DEFAULTS, obstacle_gating="symmetric")
    result = simulate((*EXP1.goal, np.pi), EXP1.start[:2], EXP1.obstacles, SQUARE, params)
    assert clearance(result, EXP1.obstacles) >= DEFAULTS.system_radius
    assert goal_distance(result) < 1e-3
    forward = run_exp1(params)
    assert clearance(forward, EXP1.obstacles) >= DEFAULTS.system_radius
