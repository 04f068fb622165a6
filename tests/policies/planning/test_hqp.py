"""The HQP baseline: its task hierarchy, local view, failures, and closed loop on the presets."""

import numpy as np
import pytest

from mrcap_env import PRESETS, make_scenario
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.presets import EXP1_PAPER_OBSTACLES
from policies.catalog import make_policy
from policies.planning.factor_graph import straight_reference
from policies.planning.factory import make_planner
from policies.planning.hqp import HQPPlanner
from policies.planning.hqp_params import HQPParams
from policies.planning.params import FactorGraphParams
from training.experiments.paper.core import Method, kinematic_run
from training.experiments.rollout import run_episode

CLOSED_LOOP = [
    pytest.param(name, marks=() if name == "tiny" else pytest.mark.slow)
    for name in PRESETS
    if name not in ("random", "pocket")
]
"""Every fixed preset but the dead end, where a local view is meant to fail (the full ones in
`make test-all`)."""


def _plan(planner: HQPPlanner, current, obstacles=None, k: int = 0):
    p = planner.params
    reference, u_ref = straight_reference((0.0, 0.0), (4.0, 0.0), p.N, p.Ts)
    return planner.plan(k, current, reference, reference, u_ref, obstacles)


def test_goal_tracking_without_obstacles_is_the_straight_run_to_the_goal() -> None:
    planner = HQPPlanner(HQPParams(N=4, Ts=8.0))
    result = _plan(planner, (0.0, 0.0))
    np.testing.assert_allclose(result.controls_xy[0], [0.125, 0.0], atol=1e-6)
    np.testing.assert_allclose(result.poses_xy[-1], [4.0, 0.0], atol=1e-6)
    assert result.status == "ok"


def test_avoidance_outranks_goal_tracking() -> None:
    p = HQPParams(N=4, Ts=2.0, system_radius=0.5, margin=0.0, damper_gain=0.5)
    planner = HQPPlanner(p)
    obstacle = np.array([[1.5, 0.2, 0.1]])
    v = _plan(planner, (0.0, 0.0), obstacle).controls_xy[0]
    offset = np.array([0.0, 0.0]) - obstacle[0, :2]
    d = np.hypot(*offset)
    # The damper row holds (level 2) and the goal task is left with a residual (level 3).
    assert (offset / d) @ v >= -p.damper_gain * (d - 0.6) / p.Ts - 1e-7
    levels = planner.last_info["levels"]
    assert [lv["name"] for lv in levels] == [
        "formation and wheel limits",
        "obstacle avoidance",
        "goal tracking",
    ]
    assert levels[1]["residual"] < 1e-7 and levels[2]["residual"] > 1e-3
    assert v[1] < 0  # slides around the obstacle, away from its side


def test_wheel_limits_outrank_everything() -> None:
    planner = HQPPlanner(HQPParams(N=2, Ts=1.0, max_speed=0.26))
    v = _plan(planner, (0.0, 0.0)).controls_xy[0]
    assert np.hypot(*v) <= 0.26 + 1e-9
    assert planner.last_info["levels"][-1]["residual"] > 1.0


def test_obstacles_out_of_sensing_range_are_not_seen() -> None:
    planner = HQPPlanner(HQPParams(N=4, Ts=8.0, sensing_range=1.0))
    far = np.array([[1.7, 0.3, 0.1]])
    assert planner.last_info == {}
    blind = _plan(planner, (0.0, 0.0), far)
    assert planner.last_info["visible_obstacles"] == 0
    np.testing.assert_array_equal(blind.controls_xy, _plan(planner, (0.0, 0.0)).controls_xy)
    near = _plan(HQPPlanner(HQPParams(N=4, Ts=8.0, sensing_range=5.0)), (0.0, 0.0), far)
    assert not np.array_equal(near.controls_xy[0], blind.controls_xy[0])


def test_a_failed_qp_keeps_the_levels_above_and_is_recorded(monkeypatch) -> None:
    import qpsolvers

    real = qpsolvers.solve_qp
    calls = []

    def fail_third(*args, **kwargs):
        calls.append(1)
        return None if len(calls) == 3 else real(*args, **kwargs)

    monkeypatch.setattr(qpsolvers, "solve_qp", fail_third)
    planner = HQPPlanner(HQPParams(N=4, Ts=2.0))
    result = _plan(planner, (0.0, 0.0), np.array([[1.5, 0.2, 0.1]]))
    assert result.status == "failed"
    assert result.solver_info["fallback"] == "goal tracking"
    assert np.all(np.isfinite(result.controls_xy)) and np.all(np.isfinite(result.poses_xy))


def test_a_solver_error_in_closed_loop_gives_a_safe_action(monkeypatch) -> None:
    import qpsolvers

    def broken(*args, **kwargs):
        raise qpsolvers.SolverError("broken")

    scenario = make_scenario("open")
    env = TransportEnv(scenario)
    expert = make_policy("hqp", scenario, mode="continuous")
    monkeypatch.setattr(qpsolvers, "solve_qp", broken)
    obs, _ = env.reset(seed=0)
    action = expert(obs)
    assert np.all(np.isfinite(action)) and env.action_space.contains(action)
    assert expert.last_info["status"] == "failed"
    assert expert.stats["failed"] == 1


def test_bad_parameters_name_the_field() -> None:
    with pytest.raises(ValueError, match="hqp.sensing_range"):
        HQPParams(sensing_range=-1.0)
    with pytest.raises(ValueError, match="hqp.damper_gain"):
        HQPParams(damper_gain=1.5)
    with pytest.raises(ValueError, match="hqp.solver"):
        HQPParams(solver="cvxopt-nonexistent")
    with pytest.raises(TypeError):
        make_planner("hqp", FactorGraphParams(), {"not_a_field": 1})


def test_factory_matches_the_factor_graph_task() -> None:
    planner = make_planner("hqp", FactorGraphParams(N=7, Ts=3.0, system_radius=0.6))
    assert (planner.params.N, planner.params.Ts, planner.params.system_radius) == (7, 3.0, 0.6)


def test_exp1_kinematic_reaches_the_goal_obstacle_free() -> None:
    run = kinematic_run(Method("hqp", "HQP", "hqp"), EXP1_PAPER_OBSTACLES, 4)
    assert run["obstacle_free"] and run["distance_to_goal_m"] < 1e-3
    assert run["statuses"] == {"ok": 20}


@pytest.mark.parametrize("mode", ["paper", "continuous"])
@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_hqp_reaches_goal_without_contact_on_every_preset(name: str, mode: str) -> None:
    scenario = make_scenario(name)
    episode = run_episode(TransportEnv(scenario), make_policy("hqp", scenario, mode=mode), seed=0)
    m = episode.metrics
    assert m["success"], m
    assert m["distance_to_goal_m"] <= scenario.goal_tolerance
    assert m["collisions"] == 0 and m["solver_failures"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hqp_keeps_clear_while_it_plans_on_random_layouts(seed: int) -> None:
    """Contact-free up to step N; a team HQP's local view has stranded may then touch a pole
    on the expert's final straight approach to the goal."""
    scenario = make_scenario("random")
    policy = make_policy("hqp", scenario, mode="continuous")
    episode = run_episode(TransportEnv(scenario), policy, seed=seed)
    horizon = policy.params.N * policy.params.Ts
    planned = episode.trace.times <= horizon
    assert not episode.trace.contacts[planned].any()
    assert np.all(np.isfinite(episode.trace.centroid_xy))


def test_hqp_is_deterministic() -> None:
    scenario = make_scenario("hw-obstacles")
    runs = [
        run_episode(TransportEnv(scenario), make_policy("hqp", scenario), seed=3).trace.centroid_xy
        for _ in range(2)
    ]
    np.testing.assert_array_equal(*runs)


@pytest.mark.slow
def test_the_pocket_traps_the_local_view_and_not_the_full_map_plan() -> None:
    scenario = make_scenario("pocket")
    horizon = scenario.planner.get("N", 20) * scenario.planner.get("Ts", 8.0)
    hqp = make_policy("hqp", scenario, mode="continuous")
    local = run_episode(TransportEnv(scenario), hqp, seed=0)
    full = run_episode(TransportEnv(scenario), make_policy("fg", scenario), seed=0)
    assert full.metrics["success"] and full.metrics["collisions"] == 0
    assert not local.metrics["success"]
    planned = local.trace.times <= horizon
    assert not local.trace.contacts[planned].any()  # stuck in front of the poles, not on them
    stuck = local.trace.centroid_xy[planned][-1]
    assert np.hypot(*(stuck - np.array([5.0, 0.0]))) < 1.6  # inside the arc
