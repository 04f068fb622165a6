"""Tests of the factor-graph centroid planner and its parameters."""

from __future__ import annotations

import dataclasses
import math

import gtsam
import numpy as np
import pytest

from policies.kinematic.pure_simulation import EXP1
from policies.planning.factor_graph import (
    CentroidPlanner,
    hinge_residuals,
    key,
    obstacle_hinge_error,
    obstacle_windows,
    straight_reference,
)
from policies.planning.params import FactorGraphParams

DEFAULTS = FactorGraphParams()


def exp1_problem(params: FactorGraphParams = DEFAULTS):
    ref, u_ref = straight_reference(EXP1.start[:2], EXP1.goal, params.N, params.Ts)
    return ref, u_ref, np.asarray(EXP1.obstacles)


def central_jacobian(function, point: np.ndarray, step: float = 1e-7) -> np.ndarray:
    columns = []
    for i in range(point.size):
        delta = np.zeros_like(point)
        delta.flat[i] = step
        columns.append((function(point + delta) - function(point - delta)) / (2 * step))
    return np.stack(columns, axis=-1)


# --- parameters -------------------------------------------------------------------------------


def test_params_defaults_are_the_code():
    assert DEFAULTS.N == 20 and DEFAULTS.Ts == 8.0
    assert DEFAULTS.factor_radius == pytest.approx(0.75)
    assert DEFAULTS.obstacle_gating == "reference"


@pytest.mark.parametrize(
    ("name", "value"),
    [("N", 0), ("Ts", -1.0), ("sigma_state", (1.0, 0.0, 0.2)), ("sigma_motion", (1e-3,)),
     ("obstacle_gating", "sideways"), ("lambda_factor", 1.0), ("error_tol", -0.1)],
)  # fmt: skip
def test_params_validation_names_field_and_value(name, value):
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(DEFAULTS, **{name: value})


def test_params_are_keyword_only_and_frozen():
    with pytest.raises(TypeError):
        FactorGraphParams(20)  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULTS.N = 10  # type: ignore[misc]


def test_paper_table2_reads_covariances_as_variances():
    table2 = FactorGraphParams.paper_table2()
    assert table2.sigma_state == pytest.approx((math.sqrt(0.1), math.sqrt(0.1), math.sqrt(0.02)))
    assert table2.sigma_anchor == table2.sigma_state
    assert table2.sigma_motion == pytest.approx((0.01, 0.01))
    assert table2.sigma_obstacle == pytest.approx(0.1)
    assert table2.error_tol == table2.relative_error_tol == table2.absolute_error_tol == 1e-2


# --- reference and gating ---------------------------------------------------------------------


def test_straight_reference_exp1_spacing():
    ref, u_ref = straight_reference((-2.0, 0.0), (7.0, 0.0), 20, 8.0)
    assert ref.shape == (21, 2) and u_ref.shape == (20, 2)
    np.testing.assert_allclose(np.diff(ref[:, 0]), 0.45)
    np.testing.assert_allclose(u_ref, [[0.05625, 0.0]] * 20)


def test_start_equal_goal_plans_zero_controls():
    ref, u_ref = straight_reference((1.0, 2.0), (1.0, 2.0), 20, 8.0)
    np.testing.assert_array_equal(u_ref, 0.0)
    result = CentroidPlanner().plan(0, ref[0], ref, ref, u_ref)
    assert result.status == "early_exit"
    np.testing.assert_array_equal(result.controls_xy, 0.0)
    # An obstacle exactly on the (degenerate) path: d = 0 everywhere, still finite.
    result = CentroidPlanner().plan(0, ref[0], ref, ref, u_ref, [(1.0, 2.0)])
    assert result.status == "ok"
    assert np.isfinite(result.poses_xy).all() and np.isfinite(result.controls_xy).all()


def test_reference_gating_matches_the_code_table():
    ref, _, obstacles = exp1_problem()
    windows = dict(
        obstacle_windows(0, ref, ref, np.column_stack([obstacles, np.zeros(5)]), DEFAULTS)
    )
    expected = {0: [7, 8, 9], 1: [9, 10, 11], 2: [12, 13], 3: [14], 4: [16, 17]}
    assert {i: list(states) for i, states in windows.items()} == expected


def test_symmetric_gating_covers_the_nearest_reference_pose():
    params = dataclasses.replace(DEFAULTS, obstacle_gating="symmetric")
    ref, _, obstacles = exp1_problem()
    windows = dict(obstacle_windows(0, ref, ref, np.column_stack([obstacles, np.zeros(5)]), params))
    assert list(windows[0]) == [6, 7, 8]  # r_6 .. r_8 are within 0.75 m of (1, 0.4)


def test_obstacle_radius_widens_the_gate():
    ref, _, _ = exp1_problem()
    pole = np.array([[4.0, 0.7, 0.2]])
    assert list(obstacle_windows(0, ref, ref, pole, DEFAULTS)[0][1]) == [13, 14, 15]


# --- obstacle factor --------------------------------------------------------------------------


def test_hinge_gradient_matches_central_differences():
    rng = np.random.default_rng(3)
    obstacle, radius, escape = np.array([1.0, 0.4]), 0.75, np.array([0.0, 1.0])
    offsets = np.concatenate([rng.uniform(-0.7, 0.7, (20, 2)), [[1e-4, -2e-4], [0.0, 3e-5]]])
    for point in obstacle + offsets:
        _, gradient = hinge_residuals(point[None], obstacle, radius, escape)
        numeric = central_jacobian(
            lambda q: hinge_residuals(q[None], obstacle, radius, escape)[0], point, step=1e-9
        )
        np.testing.assert_allclose(gradient, numeric, atol=1e-5)


def test_hinge_with_one_radius_per_position_equals_one_call_per_obstacle():
    rng = np.random.default_rng(4)
    obstacles = np.array([[1.0, 0.4, 0.75], [2.0, -0.4, 0.95]])  # (x, y, R_o)
    points, escape = rng.uniform(0.0, 3.0, (12, 2)), np.array([0.0, 1.0])
    pairs = np.repeat(np.arange(2), 6)
    residual, gradient = hinge_residuals(points, obstacles[pairs, :2], obstacles[pairs, 2], escape)
    for o, (x, y, radius) in enumerate(obstacles):
        alone = hinge_residuals(points[pairs == o], np.array([x, y]), radius, escape)
        np.testing.assert_array_equal(residual[pairs == o], alone[0])
        np.testing.assert_array_equal(gradient[pairs == o], alone[1])
    assert (residual > 0).any() and (residual == 0).any()


def test_hinge_is_finite_at_the_obstacle_centre():
    obstacle, escape = np.array([1.0, 0.4]), np.array([0.0, 1.0])
    residual, gradient = hinge_residuals(obstacle[None], obstacle, 0.75, escape)
    assert residual[0] == 1.0
    np.testing.assert_array_equal(gradient, [-escape / 0.75])


def test_obstacle_custom_factor_jacobian_matches_numerical():
    obstacle, radius, escape = np.array([2.0, -0.4]), 0.75, np.array([0.0, 1.0])
    keys = (key("c", 9), key("c", 10), key("c", 11))
    points = np.array([[2.05, -0.1], [2.5, 0.05], [2.0, -0.4]])  # the last one at d = 0
    factor = gtsam.CustomFactor(
        gtsam.noiseModel.Isotropic.Sigma(3, 0.1),
        gtsam.KeyVector(keys),
        lambda this, v, H: obstacle_hinge_error(obstacle, radius, escape, keys, this, v, H),
    )

    def values_at(flat: np.ndarray) -> gtsam.Values:
        values = gtsam.Values()
        for k, p in zip(keys, flat.reshape(-1, 2), strict=True):
            values.insert(k, p)
        return values

    analytic = np.zeros((3, 6))
    jacobians: list[np.ndarray] = [np.zeros((3, 2))] * 3
    obstacle_hinge_error(
        obstacle, radius, escape, keys, factor, values_at(points.ravel()), jacobians
    )
    for i, block in enumerate(jacobians):
        analytic[:, 2 * i : 2 * i + 2] = block
    assert np.isfinite(analytic).all()
    smooth = points[:2].ravel()  # central differences are meaningless at the d = 0 kink
    numeric = central_jacobian(
        lambda q: factor.unwhitenedError(values_at(np.concatenate([q, points[2]]))), smooth
    )
    np.testing.assert_allclose(analytic[:, :4], numeric, atol=1e-6)
    whitened = factor.linearize(values_at(points.ravel())).jacobian()[0]
    np.testing.assert_allclose(whitened, analytic / 0.1, atol=1e-9)


# --- planning ---------------------------------------------------------------------------------


def test_no_active_obstacle_returns_the_reference_untouched():
    ref, u_ref, _ = exp1_problem()
    result = CentroidPlanner().plan(0, ref[0], ref, ref, u_ref, None)
    assert result.status == "early_exit" and result.iterations == 0
    assert result.initial_error == 0.0
    np.testing.assert_array_equal(result.poses_xy, ref)
    np.testing.assert_array_equal(result.controls_xy, u_ref)


def test_first_exp1_step_takes_two_iterations_and_reaches_the_goal():
    ref, u_ref, obstacles = exp1_problem()
    result = CentroidPlanner().plan(0, ref[0], ref, ref, u_ref, obstacles)
    assert result.status == "ok" and result.iterations == 2
    assert result.final_error < result.initial_error
    assert np.linalg.norm(result.poses_xy[-1] - ref[-1]) < 1e-6
    dynamics = result.poses_xy[:-1] + DEFAULTS.Ts * result.controls_xy - result.poses_xy[1:]
    assert np.abs(dynamics).max() < 1e-4


def test_no_obstacle_option_drops_only_the_obstacle_factors():
    ref, u_ref, obstacles = exp1_problem()
    planner = CentroidPlanner()
    with_obs, _ = planner.build_graph(3, ref[3], ref, ref, u_ref, obstacles)
    without, _ = planner.build_graph(3, ref[3], ref, ref, u_ref, obstacles, no_obstacle=True)
    plain, _ = planner.build_graph(3, ref[3], ref, ref, u_ref, None)
    assert without.size() == plain.size() == with_obs.size() - 5
    assert 3 * (DEFAULTS.N - 3) == without.size()  # priors, controls, motion; anchor replaces one


def test_nan_current_position_fails_safely():
    ref, u_ref, obstacles = exp1_problem()
    result = CentroidPlanner().plan(2, [np.nan, 0.0], ref, ref, u_ref, obstacles)
    assert result.status == "failed"
    np.testing.assert_array_equal(result.poses_xy, ref)
    np.testing.assert_array_equal(result.controls_xy, u_ref)


def test_gtsam_exception_is_caught(monkeypatch):
    class Exploding:
        def __init__(self, *args):
            pass

        def error(self):
            return 1.0

        def optimize(self):
            raise RuntimeError("Indeterminant linear system detected while working near variable")

    monkeypatch.setattr(gtsam, "LevenbergMarquardtOptimizer", Exploding)
    ref, u_ref, obstacles = exp1_problem()
    result = CentroidPlanner().plan(0, ref[0], ref, ref, u_ref, obstacles)
    assert result.status == "failed" and np.isfinite(result.controls_xy).all()


def test_bad_shapes_are_programming_errors():
    ref, u_ref, _ = exp1_problem()
    with pytest.raises(ValueError, match="u_ref_xy"):
        CentroidPlanner().plan(0, ref[0], ref, ref, u_ref[:-1])
    with pytest.raises(ValueError, match="k must be"):
        CentroidPlanner().plan(20, ref[0], ref, ref, u_ref)


def test_iteration_cap_reports_not_converged():
    ref, u_ref, obstacles = exp1_problem()
    capped = CentroidPlanner(dataclasses.replace(DEFAULTS, max_iterations=1))
    result = capped.plan(0, ref[0], ref, ref, u_ref, obstacles)
    assert result.status == "not_converged" and result.iterations == 1


def test_avoidance_off_uses_reference_means_and_no_obstacle_factors():
    ref, u_ref, obstacles = exp1_problem()
    planner = CentroidPlanner(dataclasses.replace(DEFAULTS, obstacle_avoidance=False))
    shifted = ref + (0.0, 0.3)
    graph, initial = planner.build_graph(0, ref[0], shifted, ref, u_ref, obstacles)
    assert graph.size() == 3 * DEFAULTS.N
    prior = gtsam.PriorFactorVector(key("c", 1), ref[1], planner.noise.state)
    assert graph.at(0).equals(prior, 1e-12)
    np.testing.assert_array_equal(initial.atVector(key("c", 1)), shifted[1])
