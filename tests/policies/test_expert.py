"""The factor-graph expert in closed loop on the physics world."""

import numpy as np
import pytest

from mrcap_env import PRESETS, make_scenario
from mrcap_env.envs.transport import TransportEnv
from policies.expert import PlannerExpert, planner_params
from training.experiments.rollout import run_episode

CLOSED_LOOP = [
    pytest.param(name, marks=() if name == "tiny" else pytest.mark.slow)
    for name in PRESETS
    if PRESETS[name].layout is None
]
"""Every preset of a fixed layout: `tiny`'s episodes in `make test`, the others' in test-all."""


@pytest.mark.parametrize("mode", ["paper", "continuous"])
@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_expert_reaches_goal_without_contact(name: str, mode: str) -> None:
    scenario = make_scenario(name)
    env = TransportEnv(scenario)
    episode = run_episode(env, PlannerExpert(scenario, mode=mode), seed=0)
    m = episode.metrics
    assert m["success"], m
    assert m["distance_to_goal_m"] <= scenario.goal_tolerance
    assert m["collisions"] == 0
    assert m["solver_failures"] == 0


def test_expert_recovers_from_disturbance() -> None:
    scenario = make_scenario("hw-disturbance")
    env = TransportEnv(scenario)
    episode = run_episode(env, PlannerExpert(scenario, mode="paper"), seed=1)
    trace = episode.trace
    before = trace.centroid_xy[np.searchsorted(trace.times, 29.9)]
    after = trace.centroid_xy[np.searchsorted(trace.times, 30.1)]
    assert after[1] - before[1] == pytest.approx(0.40, abs=0.01)
    assert episode.metrics["success"]


def test_expert_finishes_after_robot_failure() -> None:
    scenario = make_scenario("hw-failure")
    env = TransportEnv(scenario)
    episode = run_episode(env, PlannerExpert(scenario, mode="paper"), seed=0)
    assert not episode.trace.alive[-1, 3] and episode.trace.alive[0, 3]
    assert episode.metrics["success"]


@pytest.mark.parametrize("heading", [0.7, np.pi, -2.0])
def test_expert_works_for_any_start_heading_and_team_size(heading: float) -> None:
    scenario = make_scenario("open", start=(0.0, 0.0, heading), goal=(-3.0, 2.0, 0.0), n_robots=6)
    env = TransportEnv(scenario)
    for mode in ("paper", "continuous"):
        episode = run_episode(env, PlannerExpert(scenario, mode=mode), seed=0)
        assert episode.metrics["success"], (mode, episode.metrics)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_expert_on_random_layouts(seed: int) -> None:
    scenario = make_scenario("random")
    env = TransportEnv(scenario)
    episode = run_episode(env, PlannerExpert(scenario, mode="continuous"), seed=seed)
    assert episode.metrics["success"], episode.metrics
    assert episode.metrics["collisions"] == 0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "mode"),
    [("exp1", "paper"), ("hw-disturbance", "paper"), ("hw-failure", "continuous"),
     ("random", "continuous")],
)  # fmt: skip
def test_expert_reaches_goal_on_slip_tyres(name: str, mode: str) -> None:
    """The expert needs no change for tyres that push in proportion to their slip, and loads
    the joints by less than 1 N (about 0.6 N on the default tyres)."""
    scenario = make_scenario(name, traction="slip")
    episode = run_episode(TransportEnv(scenario), PlannerExpert(scenario, mode=mode), seed=0)
    m = episode.metrics
    assert m["success"] and m["collisions"] == 0, m
    assert m["distance_to_goal_m"] <= scenario.goal_tolerance
    assert m["peak_joint_force_n"] < 1.0


@pytest.mark.parametrize("mode", ["paper", "continuous"])
def test_paper_reference_also_reaches_goal(mode: str) -> None:
    scenario = make_scenario("exp1")
    expert = PlannerExpert(scenario, mode=mode, reference="straight")
    episode = run_episode(TransportEnv(scenario), expert, seed=0)
    assert episode.metrics["success"] and episode.metrics["collisions"] == 0


def test_twist_action_mode_matches_env() -> None:
    scenario = make_scenario("exp2")
    env = TransportEnv(scenario, action_mode="twist")
    expert = PlannerExpert(scenario, mode="continuous", action_mode="twist")
    obs, _ = env.reset(seed=0)
    action = expert(obs)
    assert action.shape == env.action_space.shape and env.action_space.contains(action)
    episode = run_episode(env, expert, seed=0)
    assert episode.metrics["success"]


def test_expert_is_deterministic() -> None:
    scenario = make_scenario("hw-obstacles")
    runs = [run_episode(TransportEnv(scenario), PlannerExpert(scenario), seed=3) for _ in range(2)]
    np.testing.assert_array_equal(runs[0].trace.centroid_xy, runs[1].trace.centroid_xy)


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="mode"):
        PlannerExpert("open", mode="fast")
    with pytest.raises(ValueError, match="wheels"):
        PlannerExpert("open", mode="paper", action_mode="twist")
    with pytest.raises(TypeError):
        planner_params(make_scenario("open", planner={"not_a_field": 1}))


def test_solver_failure_gives_safe_action_and_is_recorded(monkeypatch) -> None:
    scenario = make_scenario("open")
    env = TransportEnv(scenario)
    expert = PlannerExpert(scenario, mode="continuous")

    def broken(*args, **kwargs):
        raise RuntimeError("Indeterminant linear system")

    monkeypatch.setattr("gtsam.LevenbergMarquardtOptimizer.optimize", broken)
    obs, _ = env.reset(seed=0)
    action = expert(obs)
    assert np.all(np.isfinite(action)) and env.action_space.contains(action)
    assert expert.last_info["status"] == "failed"
    assert expert.stats["failed"] == 1


def test_stateless_label_drives_to_goal_and_keeps_episode_state() -> None:
    scenario = make_scenario("open", goal=(1.0, 0.5, 0.0), planner={"N": 5})
    env = TransportEnv(scenario)
    expert = PlannerExpert(scenario, mode="continuous")
    obs, _ = env.reset(seed=0)
    first = expert(obs)
    state = expert._episode
    np.testing.assert_array_equal(expert.label(obs), expert.label(obs))
    assert expert._episode is state
    assert np.all(np.isfinite(first))
    for _ in range(600):
        obs, _, terminated, truncated, info = env.step(expert.label(obs))
        if terminated or truncated:
            break
    assert info["distance_to_goal"] < 0.05


@pytest.mark.parametrize("mode", ["paper", "continuous"])
def test_expert_goes_around_an_obstacle_on_the_straight_line(mode: str) -> None:
    scenario = make_scenario("open", obstacles=((2.5, 0.0, 0.2),))
    episode = run_episode(TransportEnv(scenario), PlannerExpert(scenario, mode=mode), seed=0)
    assert episode.metrics["success"] and episode.metrics["collisions"] == 0


@pytest.mark.parametrize("mode", ["continuous", "paper"])
def test_batch_expert_acts_as_each_teams_expert(mode: str) -> None:
    """The batched expert's actions equal each team's own expert's, bit for bit, as teams
    plan on their own schedules and one team sits out steps."""
    from mrcap_env.envs.vector import TransportVectorEnv
    from policies.batch import batch_policy

    scenario = make_scenario("random")
    env = TransportVectorEnv(3, scenario)
    obs, _ = env.reset(seed=20)
    batch = batch_policy([PlannerExpert(scenario, mode=mode) for _ in range(3)])
    alone = [PlannerExpert(scenario, mode=mode) for _ in range(3)]
    for step in range(40):
        active = np.array([True, step % 3 != 0, True])
        actions = batch(obs, active)
        for b in range(3):
            expected = alone[b](obs[b]) if active[b] else np.zeros(actions.shape[1])
            assert np.array_equal(actions[b], expected), (step, b)
        obs, *_ = env.step(actions)
    assert all(batch.plans(b) == alone[b].stats["plans"] > 0 for b in range(3))
