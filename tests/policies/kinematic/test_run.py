"""One kinematic run -> record: the task of a scenario, any planner, the record's keys."""

from __future__ import annotations

import numpy as np
import pytest

from mrcap_env import make_scenario
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics.episode import SUMMARY_KEYS
from mrcap_env.scenario.config import Disturbance
from mrcap_env.scenario.files import StepDisturbance, plan_step_at
from policies.kinematic.pure_simulation import simulate
from policies.kinematic.run import (
    KINEMATIC_KEYS,
    kinematic_disturbance,
    kinematic_params,
    run,
    run_scenario,
    scenario_task,
)
from policies.planning.factory import make_planner

TINY = make_scenario("open", n_robots=2, goal=(3.0, 0.0, 0.0), planner={"N": 5})
"""2 robots, no obstacles, 5 plan steps."""


@pytest.mark.parametrize("method", ["fg", "mpc-c", "mpc-p:gf"])
def test_a_run_records_every_key_and_the_simulated_path(method) -> None:
    out = run_scenario(TINY, method, seed=4)
    record, result = out.record, out.result
    expected = {*SUMMARY_KEYS, *KINEMATIC_KEYS, "steps", "sim_time_s", "solver_failures",
                "solver_plans", "truncated", "wall_time_s", "seed"}  # fmt: skip
    assert set(record) == expected and record["seed"] == 4
    assert record["centroid_xy"] == result.centroid_poses[:, :2].tolist()
    assert record["solver_iterations"] == int(result.lm_iterations.sum())
    assert sum(record["statuses"].values()) == record["steps"] == 5
    assert record["sim_time_s"] == 5 * out.params.Ts and record["success"]


def test_the_run_is_the_pure_simulation_of_the_scenario() -> None:
    scenario = make_scenario("exp1", planner={"N": 6})
    params = kinematic_params(scenario)
    out = run_scenario(scenario)
    task = scenario_task(scenario, params)
    direct = simulate(task.start, task.goal, task.centres, task.formation, params,
                      drive=task.drive)  # fmt: skip
    np.testing.assert_array_equal(out.result.centroid_poses, direct.centroid_poses)
    again = run(task, make_planner("fg", params), params)
    assert again.record["centroid_xy"] == out.record["centroid_xy"]


def test_a_random_layout_is_the_envs_at_that_seed_without_jitter() -> None:
    scenario = make_scenario("random", planner={"N": 3})
    env = TransportEnv(scenario)
    env.reset(seed=7)
    task = scenario_task(scenario, kinematic_params(scenario), seed=7)
    np.testing.assert_array_equal(task.start, env.start)
    np.testing.assert_array_equal(task.obstacles, env.obstacles)
    jittered = make_scenario("open", start_jitter=0.1)
    task = scenario_task(jittered, kinematic_params(jittered), seed=7)
    np.testing.assert_array_equal(task.start, jittered.start)
    assert any("start_jitter" in note for note in task.notes)


def test_a_push_is_placed_by_step_or_time_and_refused_past_n() -> None:
    params = kinematic_params(TINY)
    timed = make_scenario(TINY, events=(Disturbance(time=2 * params.Ts, dx=0.1),))
    shift, notes = kinematic_disturbance(timed, params)
    step = plan_step_at(2 * params.Ts, params.Ts)
    assert (shift.step, shift.dx, shift.dy) == (step, 0.1, 0.0)
    assert notes == [f"disturbance.time={2 * params.Ts} s applied after plan step {step}"]
    late = make_scenario(TINY, events=(Disturbance(time=99 * params.Ts, dx=0.1),))
    assert kinematic_disturbance(late, params)[0] is None
    twice = make_scenario(TINY, events=(Disturbance(time=1.0), Disturbance(time=2.0)))
    with pytest.raises(ValueError, match="applies one disturbance"):
        kinematic_disturbance(twice, params)
    past = make_scenario(TINY, events=(StepDisturbance(time=0.0, step=params.N, dx=0.1),))
    with pytest.raises(ValueError, match="disturbance.step=5: must be < planner N=5"):
        kinematic_disturbance(past, params)
