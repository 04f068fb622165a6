"""The NLopt MPC baselines (MPC-C, MPC-P) as centroid planners: pure simulation, closed loop."""

from __future__ import annotations

import dataclasses

import nlopt
import numpy as np
import pytest

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics import episode as metrics
from mrcap_env.scenario.presets import (
    EXP1_PAPER_GOAL,
    EXP1_PAPER_OBSTACLES,
    EXP1_PAPER_START,
    make_scenario,
)
from policies.catalog import make_policy
from policies.expert import PlannerExpert, planner_params
from policies.kinematic.pure_simulation import KinematicResult, simulate, square_formation
from policies.planning import mpc
from policies.planning.factor_graph import straight_reference
from policies.planning.mpc import MPCPlanner, clearance_constraints
from policies.planning.mpc_params import MPCParams
from policies.planning.params import FactorGraphParams
from training.cli.main import main

FG = FactorGraphParams()
OBSTACLES = np.asarray(EXP1_PAPER_OBSTACLES)


def run_exp1(params: MPCParams) -> KinematicResult:
    return simulate(
        EXP1_PAPER_START,
        EXP1_PAPER_GOAL[:2],
        OBSTACLES,
        square_formation(4),
        planner=MPCPlanner(params),
    )


@pytest.fixture(scope="module")
def mpc_c() -> KinematicResult:
    return run_exp1(MPCParams.paper("C", "G"))


@pytest.fixture(scope="module")
def mpc_p() -> KinematicResult:
    return run_exp1(MPCParams.paper("P", "G"))


def goal_distance(result: KinematicResult) -> float:
    return metrics.distance_to_goal(result.centroid_poses[-1, :2], result.reference_xy[-1])


def collides(result: KinematicResult) -> bool:
    return metrics.paper_collision(result.centroid_poses[:, :2], OBSTACLES)


def horizon_problem(form: str, obstacles: np.ndarray, k: int = 6) -> mpc._Horizon:
    params = MPCParams.paper(form)
    ref, u_ref = straight_reference(EXP1_PAPER_START[:2], EXP1_PAPER_GOAL[:2], params.N, params.Ts)
    return mpc._Horizon(
        params,
        np.array([0.7, 0.05]),
        ref[k + 1 : k + 3],
        u_ref[k : k + 2],
        ref[k + 2],
        obstacles,
        np.array([0.0, 1.0]),
    )


# --- parameters ------------------------------------------------------------------------------


def test_paper_columns_are_table2():
    c, p = MPCParams.paper("C"), MPCParams.paper("P", "GF")
    assert (c.w_state, c.w_terminal, c.w_control) == (1.0, 1e3, 1e-3)
    assert (c.relative_tol, c.absolute_tol, c.error_tol) == (1e-4,) * 3
    assert (p.w_state, p.w_terminal, p.w_control, p.w_motion, p.w_obstacle) == (1, 1, 1, 0.1, 1)
    assert (p.relative_tol, p.error_tol, p.algorithm) == (1e-2, 1e-2, "GF")
    assert c.horizon == 2 and c.max_evaluations == 2000 and c.obstacle_radius == 0.75
    assert MPCParams.from_spec("mpc-p:gf") == p and MPCParams.from_spec("c") == c


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("form", "X"),
        ("algorithm", "SLOW"),
        ("horizon", 0),
        ("w_state", 0.0),
        ("local_algorithm", "LD_FOO"),
        ("error_tol", -1.0),
    ],
)
def test_params_validation_names_the_field(name, value):
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(MPCParams(), **{name: value})


def test_matching_takes_the_factor_graph_horizon_and_radii():
    fg = dataclasses.replace(FG, N=12, Ts=3.0, system_radius=1.0, safety_radius=0.5)
    matched = MPCParams.paper("P").matching(fg)
    assert (matched.N, matched.Ts, matched.obstacle_radius) == (12, 3.0, 1.5)
    with pytest.raises(ValueError, match="MPC spec"):
        MPCParams.from_spec("mpc-q")


# --- gradients -------------------------------------------------------------------------------


def numeric(function, z: np.ndarray, step: float = 1e-6) -> np.ndarray:
    return np.stack(
        [(function(z + e * step) - function(z - e * step)) / (2 * step) for e in np.eye(z.size)],
        axis=-1,
    )


@pytest.mark.parametrize("form", ["C", "P"])
def test_objective_gradient_matches_finite_differences(form):
    obstacles = np.array([[1.0, 0.4, 0.0], [1.2, 0.1, 0.1], [1.5, -0.2, 0.0]])
    problem = horizon_problem(form, obstacles)
    z = problem.initial_guess() + np.random.default_rng(0).normal(0.0, 0.05, 8)
    grad = np.zeros(8)
    problem.objective(z, grad)
    expected = numeric(lambda x: np.array(problem.objective(x, np.zeros(0))), z)
    np.testing.assert_allclose(grad, expected, atol=1e-6)


def test_constraint_jacobians_match_finite_differences():
    problem = horizon_problem("C", np.array([[1.0, 0.4, 0.0], [1.2, 0.1, 0.1]]))
    z = problem.initial_guess() + np.random.default_rng(1).normal(0.0, 0.05, 8)
    for callback, size in ((problem.equality, 4), (problem.inequality, problem.n_constraints)):

        def values(x, callback=callback, size=size):
            out = np.zeros(size)
            callback(out, x, np.zeros(0))
            return out

        jacobian = np.zeros((size, 8))
        callback(np.zeros(size), z, jacobian)
        np.testing.assert_allclose(jacobian, numeric(values, z), atol=1e-7)


def test_clearance_at_the_obstacle_centre_pushes_along_the_escape_direction():
    value, grad = clearance_constraints(
        np.zeros((1, 2)), np.zeros((1, 2)), np.array([0.75]), np.array([0.0, 1.0])
    )
    assert value[0] == 0.75 and np.all(np.isfinite(grad)) and grad[0, 1] == -1.0


# --- pure simulation -------------------------------------------------------------------------


def test_mpc_c_g_reaches_the_goal_obstacle_free(mpc_c):
    assert goal_distance(mpc_c) < 0.01
    assert not collides(mpc_c)
    assert set(mpc_c.statuses) == {"ok"}
    # The robots execute exactly T·v_k: MPC and FG share the robot pipeline.
    np.testing.assert_allclose(
        np.diff(mpc_c.centroid_poses[:, :2], axis=0), FG.Ts * mpc_c.controls_xy, atol=1e-12
    )
    clearance = metrics.min_obstacle_distance(mpc_c.centroid_poses[:, :2], OBSTACLES)
    assert clearance == pytest.approx(0.75, abs=1e-3)  # the constraint radius R is active


def test_mpc_p_is_cheaper_and_less_accurate_than_mpc_c(mpc_c, mpc_p):
    assert not collides(mpc_p)
    assert mpc_p.lm_iterations.sum() < mpc_c.lm_iterations.sum() / 5
    # Table II's 1e-2 stopval: MPC-P stops correcting once f <= 0.01, so a few cm remain.
    assert 0.01 < goal_distance(mpc_p) < 0.1
    assert goal_distance(mpc_p) > 100 * goal_distance(mpc_c)
    assert "early_exit" in mpc_p.statuses


@pytest.mark.parametrize(
    ("reading", "accepted"),
    [({}, False), ({"error_tol": 0.0}, True), ({"terminal_target": "goal"}, True)],
)
def test_mpc_p_with_table_ii_meets_the_papers_goal_rule_under_some_readings(reading, accepted):
    """The paper kept parameter sets ending < 0.06 m from the goal (docs/paper.md)."""
    result = run_exp1(MPCParams.paper("P", "G", **reading))
    assert (goal_distance(result) < 0.06) == accepted


def test_mpc_p_solved_to_convergence_reaches_the_goal():
    """Table II's weights are not what leaves MPC-P short: its 1e-2 tolerances are."""
    converged = {"error_tol": 0.0, "relative_tol": 1e-8, "absolute_tol": 1e-8}
    result = run_exp1(MPCParams.paper("P", "G", **converged))
    assert goal_distance(result) < 1e-3
    assert not collides(result)


def test_mpc_p_plans_states_off_its_own_dynamics():
    planner = MPCPlanner(MPCParams.paper("P"))
    ref, u_ref = straight_reference(EXP1_PAPER_START[:2], EXP1_PAPER_GOAL[:2], FG.N, FG.Ts)
    result = planner.plan(6, ref[6] + (0.0, 0.05), ref, ref, u_ref, OBSTACLES)
    assert result.solver_info["motion_residual"] > 1e-3
    assert not np.allclose(result.states_xy[0], result.poses_xy[7], atol=1e-3)
    executed = result.poses_xy[6] + FG.Ts * result.controls_xy[6]
    np.testing.assert_allclose(result.poses_xy[7], executed)


def test_mpc_c_at_the_collision_radius_tracks_the_line_closely():
    result = run_exp1(MPCParams.paper("C", "G", safety_radius=0.0))
    deviation = metrics.average_deviation_indexed(result.centroid_poses[:, :2], result.reference_xy)
    assert deviation < 0.02 and not collides(result)  # the paper's 0.02 m, 9.04 m
    assert metrics.path_length(result.centroid_poses[:, :2]) == pytest.approx(9.04, abs=0.01)


def test_no_obstacles_follows_the_reference():
    for form in "CP":
        result = simulate(
            EXP1_PAPER_START,
            EXP1_PAPER_GOAL[:2],
            None,
            square_formation(4),
            planner=MPCPlanner(MPCParams.paper(form, "GF")),
        )
        np.testing.assert_allclose(result.centroid_poses[:, :2], result.reference_xy, atol=1e-9)


# --- failures are data ------------------------------------------------------------------------


def exp1_step(planner: MPCPlanner, k: int = 6):
    ref, u_ref = straight_reference(EXP1_PAPER_START[:2], EXP1_PAPER_GOAL[:2], FG.N, FG.Ts)
    return planner.plan(k, ref[k] + (0.0, 0.05), ref, ref, u_ref, OBSTACLES), u_ref


@pytest.mark.parametrize("algorithm", ["G", "GF"])
def test_nlopt_exception_gives_a_safe_action_and_is_recorded(monkeypatch, algorithm):
    original = mpc._Horizon.objective

    def flaky(self, z, grad):
        if self.evaluations >= 4:
            raise nlopt.RoundoffLimited()
        return original(self, z, grad)

    monkeypatch.setattr(mpc._Horizon, "objective", flaky)
    planner = MPCPlanner(MPCParams.paper("C", algorithm))
    result, _ = exp1_step(planner)
    assert result.status == "failed"
    assert np.all(np.isfinite(result.controls_xy)) and np.all(np.isfinite(result.poses_xy))
    # AUGLAG re-raises its inner optimiser's RoundoffLimited as a generic runtime_error.
    expected = {"G": "runtime_error", "GF": "RoundoffLimited"}[algorithm]
    assert result.solver_info["solver_result"] == expected
    assert result.solver_info["fallback"] == "best_evaluated"
    assert planner.last_info["status"] == "failed"


def test_nlopt_runtime_error_falls_back(monkeypatch):
    def broken(self, z0):
        raise nlopt.runtime_error("nlopt failure")

    monkeypatch.setattr(nlopt.opt, "optimize", broken)
    result, u_ref = exp1_step(MPCPlanner(MPCParams.paper("P")))
    assert result.status == "failed" and result.solver_info["solver_result"] == "runtime_error"
    np.testing.assert_allclose(result.controls_xy[6], u_ref[6])  # only the guess was evaluated


def test_evaluation_cap_is_not_converged_but_finite():
    result, _ = exp1_step(MPCPlanner(MPCParams.paper("C", max_evaluations=3)))
    assert result.status == "not_converged"
    assert result.solver_info["solver_result"] == "MAXEVAL_REACHED"
    assert np.all(np.isfinite(result.controls_xy))


def test_programming_errors_still_raise(monkeypatch):
    def buggy(self, z, grad):
        raise ZeroDivisionError("bug")

    monkeypatch.setattr(mpc._Horizon, "objective", buggy)
    with pytest.raises(ZeroDivisionError):
        exp1_step(MPCPlanner(MPCParams.paper("C")))


# --- closed loop -----------------------------------------------------------------------------


def test_evaluate_mpc_c_on_open_in_closed_loop(tmp_path, capsys):
    out = tmp_path / "mpc.json"
    assert (
        main(["evaluate", "--policy", "mpc-c", "--scenario", "open", "--json", str(out), "--quiet"])
        == 0
    )
    assert '"success": true' in out.read_text()
    assert "solver failures" in capsys.readouterr().out


@pytest.mark.parametrize("spec", ["mpc-p", "mpc-c:gf"])
def test_registry_builds_mpc_experts(spec):
    scenario = make_scenario("open")
    policy = make_policy(spec, scenario, mode="continuous")
    obs, _ = TransportEnv(scenario).reset(seed=0)
    action = policy(obs)
    assert np.all(np.isfinite(action))
    assert policy.last_info["solver_result"] and policy.last_info["horizon"] == 2
    assert policy.planner.params.algorithm == ("GF" if spec.endswith("gf") else "G")


def test_expert_records_an_mpc_failure_and_acts_safely(monkeypatch):
    monkeypatch.setattr(
        mpc._Horizon, "objective", lambda self, z, grad: (_ for _ in ()).throw(nlopt.ForcedStop())
    )
    scenario = make_scenario("open")
    env = TransportEnv(scenario)
    policy = make_policy("mpc-c", scenario, mode="continuous")
    obs, _ = env.reset(seed=0)
    action = policy(obs)
    assert np.all(np.isfinite(action)) and env.action_space.contains(action)
    assert policy.last_info["status"] == "failed"
    assert policy.last_info["solver_result"] == "ForcedStop"
    assert policy.stats["failed"] == 1


def test_expert_rejects_a_planner_with_another_horizon():
    scenario = make_scenario("open")
    wrong = MPCPlanner(MPCParams.paper("C").matching(dataclasses.replace(FG, N=7)))
    with pytest.raises(ValueError, match="differs"):
        PlannerExpert(scenario, params=planner_params(scenario), planner=wrong)
