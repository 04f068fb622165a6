"""The banded solver (`linear_solver="BANDED_CHOLESKY"`) against GTSAM's on the same graphs."""

from __future__ import annotations

import dataclasses

import gtsam
import numpy as np
import pytest

from policies.kinematic.pure_simulation import EXP1, simulate, square_formation
from policies.planning import banded
from policies.planning.factor_graph import (
    CentroidPlanner,
    key,
    obstacle_windows,
    straight_reference,
)
from policies.planning.params import FactorGraphParams

FORMATION = square_formation(4)
PAPER = FactorGraphParams()
FAST = FactorGraphParams.fast()
REVERSED = ((*EXP1.goal, np.pi), EXP1.start[:2], EXP1.obstacles)
DISCS = ((0.0, 0.0, 1.0), (3.0, 4.0), ((1.0, 1.0, 0.2), (2.0, 2.5, 0.0), (1.6, 2.2, 0.1)))
CASES = {
    "exp1": ((EXP1.start, EXP1.goal, EXP1.obstacles), {}),
    "exp1 N=10": ((EXP1.start, EXP1.goal, EXP1.obstacles), {"N": 10}),
    "exp1 N=50": ((EXP1.start, EXP1.goal, EXP1.obstacles), {"N": 50, "Ts": 3.2}),
    "reversed": (REVERSED, {}),
    "reversed symmetric": (REVERSED, {"obstacle_gating": "symmetric"}),
    "discs, heading 1 rad": (DISCS, {"safety_radius": 0.4}),
    "no obstacles": ((EXP1.start, EXP1.goal, ()), {}),
    "avoidance off": ((EXP1.start, EXP1.goal, EXP1.obstacles), {"obstacle_avoidance": False}),
}


def run(case: str, params: FactorGraphParams, **kwargs):
    (start, goal, obstacles), overrides = CASES[case]
    params = dataclasses.replace(params, **overrides)
    return simulate(start, goal, obstacles, FORMATION, params, **kwargs)


@pytest.mark.parametrize("case", CASES)
def test_banded_plans_what_gtsam_plans(case):
    ours, gtsam_run = run(case, FAST), run(case, PAPER)
    assert ours.statuses == gtsam_run.statuses
    np.testing.assert_array_equal(ours.lm_iterations, gtsam_run.lm_iterations)
    np.testing.assert_allclose(ours.centroid_poses, gtsam_run.centroid_poses, atol=1e-8)
    np.testing.assert_allclose(ours.plans_xy, gtsam_run.plans_xy, atol=1e-8)
    np.testing.assert_allclose(ours.controls_xy, gtsam_run.controls_xy, atol=1e-9)


def test_banded_keeps_the_exp1_numbers():
    result = run("exp1", FAST)
    xy = result.centroid_poses[:, :2]
    deviation = np.mean(np.linalg.norm(xy - result.reference_xy, axis=1))
    length = np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))
    assert deviation == pytest.approx(0.06274, abs=5e-6)
    assert length == pytest.approx(9.4377, abs=5e-5)
    assert int(result.lm_iterations.sum()) == 21 and result.formation_rotations == 8


def test_banded_recovers_a_disturbance_as_gtsam_does():
    push = (6, 0.0, 0.3)
    ours, gtsam_run = run("exp1", FAST, disturbance=push), run("exp1", PAPER, disturbance=push)
    np.testing.assert_array_equal(ours.lm_iterations, gtsam_run.lm_iterations)
    np.testing.assert_allclose(ours.centroid_poses, gtsam_run.centroid_poses, atol=1e-8)


def chain_ordering(k: int, N: int) -> gtsam.Ordering:
    ordering = gtsam.Ordering()
    for j in range(k, N):
        ordering.push_back(key("u", j))
        ordering.push_back(key("c", j + 1))
    return ordering


@pytest.mark.parametrize("k", [0, 7, 15])
def test_band_error_and_gradient_are_gtsams_linearisation(k):
    """At a perturbed point the NumPy error, JᵀJ and Jᵀr equal GTSAM's linearised graph."""
    N = PAPER.N
    ref, u_ref = straight_reference(EXP1.start[:2], EXP1.goal, N, PAPER.Ts)
    rng = np.random.default_rng(k)
    plan = ref + rng.normal(0.0, 0.3, ref.shape)
    current = plan[k] + 0.05
    obstacles = np.column_stack([np.asarray(EXP1.obstacles), np.zeros(5)])
    planner = CentroidPlanner(PAPER)
    graph, initial = planner.build_graph(k, current, plan, ref, u_ref, obstacles)
    hessian, eta = graph.linearize(initial).hessian(chain_ordering(k, N))

    near, escape = planner._reference_gating(ref, obstacles)
    windows = obstacle_windows(k, ref, plan, obstacles, PAPER, near_reference=near)
    assert windows  # the hinge rows are part of the comparison
    pairs = banded.pairs_from_windows(windows, obstacles, PAPER.factor_radius, k)
    problem = banded._Problem(PAPER, k, current, plan, ref, u_ref, pairs, escape)
    c, u = plan[k + 1 :], u_ref[k:]
    residuals = problem.residuals(c, u)
    gradient, band = problem.gradient_and_band(c, residuals)

    assert problem.error(residuals) == pytest.approx(graph.error(initial), rel=1e-12)
    np.testing.assert_allclose(gradient, -np.ravel(eta), rtol=1e-10, atol=1e-6)
    dense = np.zeros_like(hessian)
    n = dense.shape[0]
    for offset in range(banded._BAND + 1):
        diagonal = band[banded._BAND - offset, offset:]
        dense[np.arange(n - offset), np.arange(offset, n)] = diagonal
        dense[np.arange(offset, n), np.arange(n - offset)] = diagonal
    np.testing.assert_allclose(dense, hessian, rtol=1e-10, atol=1e-6)
    assert np.all(np.abs(np.triu(hessian, banded._BAND + 1)) == 0.0)  # the band holds it all


@pytest.mark.parametrize("params", [PAPER, FAST], ids=["gtsam", "banded"])
def test_one_planner_reused_across_episodes_equals_fresh_planners(params):
    """The per-episode caches (control priors, anchor, gating) follow a new episode."""
    shared = CentroidPlanner(params)
    for case in ("exp1", "reversed", "no obstacles", "exp1"):
        (start, goal, obstacles), _ = CASES[case]
        reused = simulate(start, goal, obstacles, FORMATION, planner=shared)
        alone = simulate(start, goal, obstacles, FORMATION, params)
        np.testing.assert_array_equal(reused.centroid_poses, alone.centroid_poses)
        np.testing.assert_array_equal(reused.lm_iterations, alone.lm_iterations)


def test_banded_is_a_named_linear_solver():
    assert FAST.linear_solver == "BANDED_CHOLESKY" and FAST.ordering == PAPER.ordering
    assert dataclasses.replace(FAST, linear_solver="SEQUENTIAL_QR") == PAPER
    with pytest.raises(ValueError, match="linear_solver"):
        FactorGraphParams(linear_solver="BANDED_QR")  # type: ignore[arg-type]


def test_banded_nan_current_position_fails_safely():
    N = FAST.N
    ref, u_ref = straight_reference(EXP1.start[:2], EXP1.goal, N, FAST.Ts)
    result = CentroidPlanner(FAST).plan(2, [np.nan, 0.0], ref, ref, u_ref, EXP1.obstacles)
    assert result.status == "failed"
    np.testing.assert_array_equal(result.poses_xy, ref)
    np.testing.assert_array_equal(result.controls_xy, u_ref)


def test_banded_iteration_cap_reports_not_converged():
    capped = dataclasses.replace(FAST, max_iterations=1)
    ref, u_ref = straight_reference(EXP1.start[:2], EXP1.goal, capped.N, capped.Ts)
    ours = CentroidPlanner(capped).plan(0, ref[0], ref, ref, u_ref, EXP1.obstacles)
    theirs = CentroidPlanner(dataclasses.replace(PAPER, max_iterations=1)).plan(
        0, ref[0], ref, ref, u_ref, EXP1.obstacles
    )
    assert ours.status == theirs.status == "not_converged" and ours.iterations == 1
    np.testing.assert_allclose(ours.poses_xy, theirs.poses_xy, atol=1e-9)
