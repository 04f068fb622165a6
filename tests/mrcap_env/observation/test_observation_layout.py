"""The layouts' decoding helpers invert what `build` encodes."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mrcap_env.kinematics import wrap_angle
from mrcap_env.observation.agent import AgentObservationLayout
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.state import WorldState

N_ROBOTS, N_SLOTS, TIME_LIMIT = 4, 3, 120.0
START = np.array([-3.0, 1.0, 0.4])
GOAL = np.array([6.0, -2.0, 0.0])
OBSTACLES = np.array([[1.0, 0.5, 0.1], [2.5, -1.0, 0.2]])
"""Fewer obstacles than slots, so one slot stays empty."""


def _state(rng: np.random.Generator, alive: np.ndarray) -> WorldState:
    n = len(alive)
    poses = np.column_stack([rng.uniform(-2, 2, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    return WorldState(
        time=37.5,
        payload_pose=np.array([0.3, -0.2, 2.0]),
        payload_twist=np.array([0.1, -0.05, 0.02]),
        robot_poses=poses,
        robot_wheels=rng.uniform(-5, 5, (n, 2)),
        robot_commands=np.zeros((n, 2)),
        robot_alive=alive,
        lateral_speed=np.zeros(n),
        joint_force=np.zeros(n),
        joint_error=np.zeros(n),
        clearance=1.0,
        contact=False,
    )


@pytest.fixture
def encoded() -> tuple[ObservationLayout, WorldState, np.ndarray]:
    layout = ObservationLayout(N_ROBOTS, N_SLOTS)
    state = _state(np.random.default_rng(0), np.array([True, False, True, True]))
    obs = layout.build(state, START, GOAL, OBSTACLES, 7.9, TIME_LIMIT)
    return layout, state, obs.astype(np.float64)


def test_helpers_invert_the_global_observation(encoded) -> None:
    layout, state, obs = encoded
    tol = 1e-5  # the observation is float32
    assert layout.heading(obs) == pytest.approx(state.payload_pose[2], abs=tol)
    np.testing.assert_allclose(
        layout.payload_position(obs), state.payload_pose[:2] - GOAL[:2], atol=tol
    )
    np.testing.assert_allclose(layout.start_position(obs), START[:2] - GOAL[:2], atol=tol)
    assert layout.angle(obs, "start_heading") == pytest.approx(START[2], abs=tol)
    bearing = np.arctan2(*(GOAL[:2] - START[:2])[::-1])
    assert layout.angle(obs, "start_to_goal") == pytest.approx(bearing, abs=tol)
    alive = state.robot_alive
    np.testing.assert_array_equal(layout.flag(obs, "robot_alive"), alive)
    error = wrap_angle(layout.angle(obs, "robot_heading") - state.robot_poses[:, 2])
    np.testing.assert_allclose(error[alive], 0.0, atol=tol)
    np.testing.assert_array_equal(layout.flag(obs, "obstacles"), [True, True, False])
    circles = layout.obstacle_circles(obs)
    expected = np.column_stack([OBSTACLES[:, :2] - GOAL[:2], OBSTACLES[:, 2]])
    np.testing.assert_allclose(circles, expected, atol=tol)
    assert layout.time_left(obs) == pytest.approx(1.0 - state.time / TIME_LIMIT, abs=tol)
    assert layout.elapsed_time(obs, TIME_LIMIT) == pytest.approx(state.time, abs=1e-4)


def test_helpers_broadcast_over_a_batch(encoded) -> None:
    layout, _, obs = encoded
    batch = np.stack([obs, obs, obs])
    assert layout.heading(batch).shape == (3,)
    assert layout.angle(batch, "robot_heading").shape == (3, N_ROBOTS)
    assert layout.flag(batch, "robot_alive").shape == (3, N_ROBOTS)
    assert layout.flag(batch, "obstacles").shape == (3, N_SLOTS)
    assert layout.elapsed_time(batch, TIME_LIMIT).shape == (3,)
    np.testing.assert_array_equal(
        layout.angle(batch, "robot_heading")[1], layout.angle(obs, "robot_heading")
    )


def test_helpers_reject_slices_of_another_kind(encoded) -> None:
    layout, _, obs = encoded
    with pytest.raises(ValueError, match="payload_twist"):
        layout.angle(obs, "payload_twist")
    with pytest.raises(ValueError, match="robot_wheels"):
        layout.flag(obs, "robot_wheels")


def test_helpers_invert_the_local_observations() -> None:
    layout = AgentObservationLayout(N_ROBOTS, N_SLOTS)
    alive = np.array([True, True, False, True])
    state = _state(np.random.default_rng(1), alive)
    obs = layout.build(state, GOAL, OBSTACLES, 7.9, TIME_LIMIT).astype(np.float64)
    heading = state.robot_poses[:, 2]
    relative = wrap_angle(layout.angle(obs, "payload_heading") - (state.payload_pose[2] - heading))
    np.testing.assert_allclose(relative[alive], 0.0, atol=1e-5)
    np.testing.assert_array_equal(layout.flag(obs, "alive"), alive)
    others = (np.arange(N_ROBOTS)[:, None] + np.arange(1, N_ROBOTS)[None, :]) % N_ROBOTS
    np.testing.assert_array_equal(layout.flag(obs, "neighbours")[alive], alive[others][alive])
    np.testing.assert_array_equal(layout.flag(obs, "obstacles")[alive], [[True, True, False]] * 3)
    goal_distance = np.hypot(*(GOAL[:2] - state.payload_pose[:2]))
    to_goal = layout.get(obs, "payload_to_goal")
    np.testing.assert_allclose(
        np.hypot(to_goal[alive, 0], to_goal[alive, 1]), goal_distance, atol=1e-5
    )
    np.testing.assert_allclose(layout.elapsed_time(obs, TIME_LIMIT), state.time, atol=1e-4)
    with pytest.raises(ValueError, match="wheels"):
        layout.flag(obs, "wheels")


@pytest.mark.parametrize("local", [False, True])
def test_a_batch_builds_what_each_team_builds(local: bool) -> None:
    """Teams with different obstacle counts (padded) get their own observation bitwise."""
    rng = np.random.default_rng(2)
    states = [_state(rng, alive) for alive in ([True] * 4, [True, False, True, True])]
    fields = ("payload_pose", "payload_twist", "robot_poses", "robot_wheels", "robot_alive")
    batch = SimpleNamespace(
        time=np.array([s.time for s in states]),
        **{f: np.stack([getattr(s, f) for s in states]) for f in fields},
    )
    padded = np.zeros((2, 2, 3))
    padded[0], padded[1, :1] = OBSTACLES, OBSTACLES[:1]
    valid = np.array([[True, True], [True, False]])
    teams = [OBSTACLES, OBSTACLES[:1]]
    starts, goals = np.stack([START, -START]), np.stack([GOAL, GOAL + 1.0])
    limits, times = np.array([7.9, 6.0]), np.array([TIME_LIMIT, 60.0])
    if local:
        layout = AgentObservationLayout(N_ROBOTS, N_SLOTS)
        built = layout.build_batch(batch, goals, padded, limits, times, valid)
        singles = [layout.build(states[b], goals[b], teams[b], limits[b], times[b]) for b in (0, 1)]
    else:
        layout = ObservationLayout(N_ROBOTS, N_SLOTS)
        built = layout.build_batch(batch, starts, goals, padded, limits, times, valid)
        singles = [
            layout.build(states[b], starts[b], goals[b], teams[b], limits[b], times[b])
            for b in (0, 1)
        ]
    assert built.dtype == np.float32
    assert built.tobytes() == np.stack(singles).tobytes()
