"""`mrcap simulate` and `mrcap scenario`: both worlds, clean errors, and invariant results."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from mrcap_env import PRESETS, make_scenario
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics.episode import CENTROID_ROTATION_THRESHOLD_RAD, SUMMARY_KEYS
from mrcap_env.metrics.measures import SYSTEM_RADIUS_M
from mrcap_env.scenario import formations
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.files import (
    StepDisturbance,
    load_scenario,
    plan_step_at,
    scenario_from_dict,
)
from policies.kinematic import pure_simulation
from training.cli.main import main
from training.experiments.simulate import KINEMATIC_KEYS, run_kinematic, run_physics

EXAMPLE = Path(__file__).parents[3] / "examples" / "my-slalom.yaml"
WALL_CLOCK = ("optimization_time_s", "wall_time_s", "solve_time_s")
PROPERTY = settings()  # the profile's budget (tests/conftest.py)


def example_with(tmp_path: Path, **planner: int) -> Path:
    """The example file with its planner line replaced (a small N keeps physics fast)."""
    text = EXAMPLE.read_text()
    line = "planner: {N: 20, Ts: 8.0}"
    assert line in text
    path = tmp_path / "small.yaml"
    path.write_text(text.replace(line, f"planner: {json.dumps({'Ts': 8.0, **planner})}"))
    return path


def run_cli(argv: list[str], tmp_path: Path) -> dict:
    out = tmp_path / "out.json"
    assert main([*argv, "--json", str(out)]) == 0
    return json.loads(out.read_text())


# --------------------------------------------------------------------------- both worlds


def test_the_example_runs_in_the_kinematic_world(tmp_path, capsys) -> None:
    png = tmp_path / "k.png"
    data = run_cli(["simulate", str(EXAMPLE), "--world", "kinematic", "--png", str(png)],
                   tmp_path)  # fmt: skip
    assert png.stat().st_size > 0
    assert {*SUMMARY_KEYS, *KINEMATIC_KEYS, "steps", "solver_failures"} <= set(data)
    assert data["planner"]["N"] == 20 and data["planner"]["system_radius"] == 0.5
    assert len(data["centroid_xy"]) == 21 and len(data["lm_iterations"]) == 20
    assert data["disturbance"] == {"step": 3, "dx": 0.0, "dy": 0.4}
    assert data["centroid_xy"][4][1] == pytest.approx(0.4, abs=0.05)  # shifted after step 3
    assert data["success"] and not data["collision"] and data["collisions"] == 0
    assert data["min_obstacle_distance_m"] > 0.5
    assert "collision (0.5 m check)" in capsys.readouterr().out


@pytest.mark.parametrize("policy", ["mpc-c", "mpc-p"])
def test_the_mpc_planners_run_in_the_kinematic_world(policy, tmp_path) -> None:
    data = run_cli(["simulate", str(example_with(tmp_path, N=8)), "--policy", policy], tmp_path)
    assert data["policy"] == policy and len(data["lm_iterations"]) == 8
    assert data["distance_to_goal_m"] < 0.2  # MPC-P is not exact
    # With N = 8 the samples clear the poles (the paper's check) but the segments between
    # them cut within 0.5 m of one, which `collision` reports.
    assert not data["paper_collision"]
    assert data["min_obstacle_distance_m"] <= data["paper_min_obstacle_distance_m"]


def test_the_example_runs_on_the_physics_world(tmp_path) -> None:
    small = example_with(tmp_path, N=4)
    png = tmp_path / "p.png"
    data = run_cli(["simulate", str(small), "--world", "physics", "--mode", "continuous",
                    "--png", str(png)], tmp_path)  # fmt: skip
    assert png.stat().st_size > 0 and data["mode"] == "continuous"
    kinematic = run_kinematic(load_scenario(small)).record
    assert set(kinematic) - set(data) == set(KINEMATIC_KEYS)  # evaluate's keys in both
    assert data["success"] and data["collisions"] == 0 and data["planner"]["N"] == 4


def test_a_preset_name_runs_and_a_time_gives_the_plan_step(capsys) -> None:
    run = run_kinematic(PRESETS["hw-disturbance"])
    step = plan_step_at(30.0, run.params.Ts)
    assert run.disturbance == pure_simulation.Disturbance(step, 0.0, 0.4) and step == 3
    assert main(["simulate", "hw-failure", "--world", "kinematic"]) == 0
    assert "no robot failures" in capsys.readouterr().err


def test_a_random_layout_is_drawn_as_the_env_draws_it() -> None:
    env = TransportEnv("random")
    env.reset(seed=3)
    run = run_kinematic(make_scenario("random", planner={"N": 4}), seed=3)
    np.testing.assert_array_equal(run.start, env.start)
    np.testing.assert_array_equal(run.obstacles, env.obstacles)


# --------------------------------------------------------------------------- scenario CLI


def test_scenario_dump_writes_presets_that_load_back(capsys) -> None:
    assert main(["scenario", "dump", "exp1"]) == 0
    assert load_scenario(capsys.readouterr().out) == PRESETS["exp1"]
    assert main(["scenario", "dump", "hw-failure", "--json"]) == 0
    assert scenario_from_dict(json.loads(capsys.readouterr().out)) == PRESETS["hw-failure"]
    assert main(["scenario", "dump", "exp1", "--template"]) == 0
    template = capsys.readouterr().out
    assert load_scenario(template) == PRESETS["exp1"]
    assert "traction: coulomb  # Tyre model" in template and "#   min_distance: 6.0" in template
    assert main(["scenario", "dump", "hw-failure", "--json", "--template"]) == 0
    full = json.loads(capsys.readouterr().out)
    assert scenario_from_dict(full) == PRESETS["hw-failure"] and "slip_damping" in full


def test_scenario_validate_accepts_the_example(capsys) -> None:
    assert main(["scenario", "validate", str(EXAMPLE)]) == 0
    assert "ok (my-slalom: 4 robots" in capsys.readouterr().out


@pytest.mark.parametrize(("text", "extra", "message"), [
    ("start: [0, 0]\n", [], "bad.yaml: goal: missing"),
    ("goal: [5, 0]\nobstacles: [[0.2, 0.1]]\n", ["--world", "physics"],
     "bad.yaml: start=(0.0, 0.0, 0.0): team"),
    ("goal: [5, 0]\nrobots: {count: 2, formation: [[0.1, 0], [0.1, 3]]}\n",
     ["--world", "physics"], "robots.formation: robots 0 and 1 are"),
    ("goal: [5, 0]\nrobots: {count: four}\n", [], "robots.count: expected an integer"),
    ("goal: [5, 0]\nplanner: {n: 4}\n", [], "planner.n: unknown planner parameter; did you "
     "mean 'N'?"),
    ("goal: [5, 0]\nplanner: {Ts: fast}\n", [], "planner.Ts: expected a number, got 'fast'"),
    ("goal: [5, 0]\nplanner: {N: 0}\n", [], "planner.N must be a positive int"),
    ("goal: [5, 0]\nplanner: {N: 4}\ndisturbance: {step: 4, time: 1}\n", [],
     "disturbance.step=4: must be < planner N=4"),
    ("goal: [5, 0]\n", ["--policy", "nope"], "--policy 'nope': choose fg, mpc-c, mpc-p or hqp"),
    ("goal: [5, 0]\n", ["--mode", "paper"], "--mode and --reference apply to the physics"),
])  # fmt: skip
def test_bad_files_exit_2_with_one_line(text, extra, message, tmp_path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    for argv in (["simulate", str(bad), *extra], ["scenario", "validate", str(bad)]):
        if extra and extra[0] != "--world" and argv[0] == "scenario":
            continue
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_neither_file_nor_preset_exits_2(capsys) -> None:
    assert main(["simulate", "exp9"]) == 2
    assert "exp9: no such scenario file or preset" in capsys.readouterr().err


# --------------------------------------------------------------------------- invariance


def linear(angle: float, mirror: bool) -> np.ndarray:
    """The (2, 2) map: a mirror (y -> -y) if asked, then a rotation by `angle` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]]) @ np.diag([1.0, -1.0 if mirror else 1.0])


def transformed(scenario: Scenario, angle: float, shift: np.ndarray, mirror: bool) -> Scenario:
    """The scenario mirrored if asked, then rotated by `angle` and shifted by `shift` [m]."""
    matrix, sign = linear(angle, mirror), -1.0 if mirror else 1.0

    def pose(p) -> tuple:
        return (*(matrix @ p[:2] + shift), angle + sign * p[2])

    pairs = formations.resolve(scenario.formation, scenario.n_robots, scenario.robot.radius)
    events = tuple(
        dataclasses.replace(e, **dict(zip(("dx", "dy"), matrix @ (e.dx, e.dy), strict=True)))
        for e in scenario.events
    )
    return dataclasses.replace(
        scenario, start=pose(scenario.start), goal=pose(scenario.goal),
        obstacles=tuple((*(matrix @ o[:2] + shift), o[2]) for o in scenario.obstacles),
        formation=tuple((r, sign * psi) for r, psi in pairs), events=events)  # fmt: skip


@st.composite
def layouts(draw) -> Scenario:
    """A random slalom: start, goal, 0-4 obstacles near the line, a team, maybe a push.

    No obstacle lies on the line: there, passing left or right costs the same and the side
    taken is up to rounding, so a moved layout may take the other one.
    """
    length, N = draw(st.floats(4.0, 9.0)), draw(st.integers(4, 8))
    beside = st.tuples(st.floats(1.8, length - 1.8), st.floats(0.15, 0.8), st.sampled_from([-1, 1]))
    obstacles = [(x, side * y) for x, y, side in draw(st.lists(beside, max_size=4))]
    events = ()
    if draw(st.booleans()):
        step = draw(st.integers(0, N - 1))
        push = draw(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)))
        events = (StepDisturbance(step=step, time=8.0 * (step + 1), dx=push[0], dy=push[1]),)
    heading = draw(st.floats(-math.pi, math.pi))
    # At exactly the 10 deg rotation threshold, rounding decides whether the formation turns.
    assume(abs(abs(heading) - CENTROID_ROTATION_THRESHOLD_RAD) > 1e-6)
    try:
        return make_scenario(
            "open", n_robots=draw(st.integers(2, 6)), formation=draw(st.sampled_from(
                ["square", "ring", "grid"])),
            start=(0.0, 0.0, heading), goal=(length, 0.0, 0.0),
            obstacles=tuple((x, y, 0.05) for x, y in obstacles), events=events,
            planner={"N": N, "Ts": 8.0, "obstacle_gating": draw(st.sampled_from(
                ["reference", "symmetric"]))})  # fmt: skip
    except ValueError:  # a team that does not fit beside an obstacle at start or goal
        assume(False)


CHECK_FLAGS = ("collisions", "collision", "paper_collision")
"""Metrics that threshold the centroid's distance to a pole at the 0.5 m check radius."""


def on_the_check_radius(record: dict) -> bool:
    """Whether the centroid passes a pole at the check radius, to rounding: there two paths
    equal to 1e-9 may fall on either side of it, and the flags of `CHECK_FLAGS` with them."""
    distances = (record["min_obstacle_distance_m"], record["paper_min_obstacle_distance_m"])
    return any(abs(d - SYSTEM_RADIUS_M) < 1e-6 for d in distances)


def assert_same_metrics(a: dict, b: dict) -> None:
    boundary = on_the_check_radius(a) or on_the_check_radius(b)
    for key, value in a.items():
        if key in WALL_CLOCK or key == "centroid_xy" or (boundary and key in CHECK_FLAGS):
            continue
        if isinstance(value, float):
            assert b[key] == pytest.approx(value, abs=1e-6, nan_ok=True), key
        else:
            assert b[key] == value, key


@PROPERTY
@given(
    scenario=layouts(),
    angle=st.floats(-math.pi, math.pi),
    mirror=st.booleans(),
    shift=st.tuples(st.floats(-30, 30), st.floats(-30, 30)),
)
def test_moving_a_layout_moves_the_trajectory_and_keeps_every_metric(scenario, angle, mirror,
                                                                     shift) -> None:  # fmt: skip
    shift, matrix = np.asarray(shift), linear(angle, mirror)
    base_run = run_kinematic(scenario)
    moved_run = run_kinematic(transformed(scenario, angle, shift, mirror))
    base, moved = base_run.result, moved_run.result
    np.testing.assert_allclose(
        moved.centroid_poses[:, :2], base.centroid_poses[:, :2] @ matrix.T + shift, atol=1e-6
    )
    np.testing.assert_allclose(
        moved.robot_poses[..., :2], base.robot_poses[..., :2] @ matrix.T + shift, atol=1e-6
    )
    sign = -1.0 if mirror else 1.0
    turn = moved.centroid_poses[:, 2] - angle - sign * base.centroid_poses[:, 2]
    np.testing.assert_allclose(np.angle(np.exp(1j * turn)), 0.0, atol=1e-6)
    assert_same_metrics(base_run.record, moved_run.record)


@PROPERTY
@given(scenario=layouts(), counts=st.lists(st.integers(2, 9), min_size=2, max_size=2))
@example(  # the centroid passes the pole at exactly the 0.5 m check radius
    scenario=make_scenario("open", start=(0.0, 0.0, 1.5), goal=(4.0, 0.0, 0.0),
                           obstacles=((2.0, -0.5, 0.05),), n_robots=2, formation="square",
                           planner={"N": 4, "Ts": 8.0, "obstacle_gating": "reference"}),
    counts=[2, 3],
)  # fmt: skip
def test_the_number_of_robots_does_not_change_the_centroid_path(scenario, counts) -> None:
    runs = []
    for count in counts:
        try:
            runs.append(run_kinematic(dataclasses.replace(scenario, n_robots=count,
                                                          formation="ring")))  # fmt: skip
        except ValueError:  # this team does not fit beside an obstacle at start or goal
            assume(False)
    a, b = (r.result for r in runs)
    np.testing.assert_allclose(a.centroid_poses[:, :2], b.centroid_poses[:, :2], atol=1e-9)
    assert_same_metrics(runs[0].record, runs[1].record)  # the formation stays rigid: error 0


def test_moving_a_layout_on_the_physics_world_keeps_the_metrics_roughly() -> None:
    scenario = make_scenario("open", n_robots=2, formation="ring", goal=(3.0, 0.0, 0.0),
                             obstacles=((1.5, 0.9, 0.05),), planner={"N": 4},
                             time_limit=120.0)  # fmt: skip
    angle, shift = 2.0, np.array([5.0, -3.0])
    (a, _), (b, _) = (
        run_physics(s, mode="continuous", reference="straight")
        for s in (scenario, transformed(scenario, angle, shift, mirror=True))
    )
    matrix = linear(angle, mirror=True)
    assert a.metrics["success"] and b.metrics["success"]
    np.testing.assert_allclose(b.trace.centroid_xy, a.trace.centroid_xy @ matrix.T + shift,
                               atol=0.02)  # fmt: skip
    for key in ("path_length_m", "avg_deviation_m", "time_to_goal_s", "min_clearance_m"):
        assert b.metrics[key] == pytest.approx(a.metrics[key], rel=0.02, abs=0.02), key


def test_mpc_parameters_in_a_scenario_file_reach_the_mpc(tmp_path) -> None:
    from policies.catalog import make_policy
    from training.cli.scenario import read_scenario

    path = tmp_path / "mpc.yaml"
    path.write_text("goal: [5.0, 0.0]\nplanner: {N: 10, mpc: {w_control: 0.1}}\n")
    scenario = read_scenario(str(path))
    policy = make_policy("mpc-p", scenario)
    assert policy.planner.params.w_control == 0.1 and policy.planner.params.N == 10
    bad = tmp_path / "bad.yaml"
    bad.write_text("goal: [5.0, 0.0]\nplanner: {mpc: {w_contrl: 1.0}}\n")
    with pytest.raises(ValueError, match="did you mean 'w_control'"):
        read_scenario(str(bad))
