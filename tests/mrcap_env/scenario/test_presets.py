"""Scenario validation and the `random` preset's layouts."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import mrcap_env
from mrcap_env import PRESETS, make_scenario
from mrcap_env.scenario.config import RobotFailure


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"payload_mass": -1.0}, "payload_mass"),
        ({"mass": -1.0}, "robot.mass"),
        ({"wheel_radius": 0.0}, "robot.wheel_radius"),
        ({"n_robots": 0}, "n_robots"),
        ({"n_robots": 2, "formation": ((0.3, 0.0), (0.3, 0.1))}, "formation"),
        ({"formation": ((0.6, 0.0),)}, "formation"),
        ({"obstacles": ((0.0, 0.0, 0.3),)}, "start"),
        ({"goal": (1.0, 2.0)}, "goal"),
        ({"control_period": 0.03}, "control_period"),
        ({"time_limit": 0.0}, "time_limit"),
        ({"dt": float("nan")}, "dt"),
        ({"traction": "grippy"}, "traction"),
        ({"slip_damping": 0.0}, "slip_damping"),
        ({"slip_damping": float("inf")}, "slip_damping"),
    ],
)
def test_invalid_field_raises_naming_it(overrides: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        make_scenario("open", **overrides)


def test_start_inside_obstacle_message_is_readable() -> None:
    with pytest.raises(ValueError, match=r"scenario\.start=\(0\.0, 0\.0, 0\.0\).*overlaps"):
        make_scenario("open", obstacles=((0.0, 0.0, 0.3),))


def test_failure_of_missing_robot_raises() -> None:
    with pytest.raises(ValueError, match="n_robots"):
        make_scenario("open", n_robots=2, events=(RobotFailure(time=1.0, robot=2),))


def test_unknown_preset_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match="unknown scenario 'exp3'") as err:
        make_scenario("exp3")
    for name in PRESETS:
        assert repr(name) in str(err.value)


def test_unknown_override_suggests_the_closest_field() -> None:
    with pytest.raises(ValueError, match=r"unknown scenario field 'n_robot'.*'n_robots'"):
        make_scenario("open", n_robot=3)


def test_reward_overrides_change_only_the_named_weights() -> None:
    scenario = make_scenario("random", reward={"joint_stress": -0.01})
    assert scenario.reward.joint_stress == -0.01
    assert scenario.reward.progress == make_scenario("random").reward.progress
    env = gym.make(mrcap_env.ENV_ID, scenario="open", reward={"success": 5})
    assert env.unwrapped.scenario.reward.success == 5.0
    with pytest.raises(ValueError, match="did you mean 'joint_stress'"):
        make_scenario("random", reward={"joint_stres": -0.01})
    with pytest.raises(ValueError, match="reward"):
        make_scenario("random", reward=3)


def test_scenario_of_wrong_type_raises_type_error() -> None:
    with pytest.raises(TypeError, match="scenario"):
        make_scenario(42)


@pytest.mark.parametrize("name", [n for n, s in PRESETS.items() if s.formation == "hardware"])
def test_hardware_formation_needs_four_robots(name: str) -> None:
    with pytest.raises(ValueError, match="hardware.*n_robots=4"):
        make_scenario(name, n_robots=3)


def test_errors_surface_through_gym_make() -> None:
    with pytest.raises(ValueError, match="payload_mass"):
        gym.make(mrcap_env.ENV_ID, scenario="open", payload_mass=-2.0)
    with pytest.raises(ValueError, match="action_mode"):
        gym.make(mrcap_env.ENV_ID, scenario="open", action_mode="torque")
    # Gymnasium warns about the unknown render mode before the env rejects it.
    with (
        pytest.warns(UserWarning, match="not in the possible render_modes"),
        pytest.raises(ValueError, match="render_mode"),
    ):
        gym.make(mrcap_env.ENV_ID, scenario="open", render_mode="ascii")


@pytest.mark.parametrize("name", PRESETS)
def test_presets_are_valid_and_overridable(name: str) -> None:
    base = PRESETS[name]
    assert make_scenario(name) is base
    changed = make_scenario(name, time_limit=12.0)
    assert changed.time_limit == 12.0
    assert changed.n_robots == base.n_robots


# The `random` preset -------------------------------------------------------------------------

SEEDS = range(20)


@pytest.fixture(scope="module")
def random_layouts() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(start, goal, obstacles) of the `random` preset for 20 seeds."""
    env = gym.make(mrcap_env.ENV_ID, scenario="random").unwrapped
    layouts = []
    for seed in SEEDS:
        env.reset(seed=seed)
        layouts.append((env.start.copy(), env.goal.copy(), env.obstacles.copy()))
    return layouts


def test_random_layouts_are_feasible(random_layouts: list) -> None:
    scenario = PRESETS["random"]
    layout = scenario.layout
    x0, y0, x1, y1 = layout.area
    lo, hi = layout.n_obstacles
    for start, goal, obstacles in random_layouts:
        assert lo <= len(obstacles) <= hi
        assert np.hypot(*(goal[:2] - start[:2])) >= layout.min_distance
        for pose in (start, goal):
            assert x0 <= pose[0] <= x1 and y0 <= pose[1] <= y1
            gaps = np.hypot(*(obstacles[:, :2] - pose[:2]).T) - obstacles[:, 2]
            assert gaps.min() > scenario.team_radius
        assert np.all(
            (obstacles[:, 2] >= layout.obstacle_radius[0])
            & (obstacles[:, 2] <= layout.obstacle_radius[1])
        )


def test_random_layouts_differ_per_seed_and_repeat_per_seed(random_layouts: list) -> None:
    starts = {tuple(start) for start, _, _ in random_layouts}
    goals = {tuple(goal) for _, goal, _ in random_layouts}
    assert len(starts) == len(goals) == len(SEEDS)
    env = gym.make(mrcap_env.ENV_ID, scenario="random").unwrapped
    env.reset(seed=SEEDS[3])
    np.testing.assert_array_equal(env.obstacles, random_layouts[3][2])


def test_random_start_heading_is_random_and_used(random_layouts: list) -> None:
    headings = np.array([start[2] for start, _, _ in random_layouts])
    assert np.all(np.abs(headings) <= math.pi)
    assert np.ptp(headings) > math.pi  # spread over the circle, not a constant
    env = gym.make(mrcap_env.ENV_ID, scenario="random").unwrapped
    obs, _ = env.reset(seed=SEEDS[5])
    heading = random_layouts[5][0][2]
    np.testing.assert_allclose(env.state.payload_pose[2], heading)
    np.testing.assert_allclose(env.state.robot_poses[:, 2], heading)
    np.testing.assert_allclose(
        env.layout.get(obs, "payload_heading"), [math.cos(heading), math.sin(heading)], atol=1e-6
    )
