"""The batched world against the single-team world it must reproduce team by team."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from mrcap_env.scenario.config import Disturbance, RobotFailure
from mrcap_env.scenario.presets import PRESETS, make_scenario, sample_layout
from mrcap_env.world.batch import (
    ROBOTS_PER_SPACE,
    BatchWorld,
    check_batch_actions,
    check_team_count,
)
from mrcap_env.world.physics import World

TOLERANCE = 1e-6
"""Largest difference to the single world over 300 steps [m, rad, m/s, N]."""
FIELDS = (
    "payload_pose",
    "payload_twist",
    "robot_poses",
    "robot_wheels",
    "robot_commands",
    "lateral_speed",
    "joint_force",
    "joint_error",
)


def early_events(name: str):
    """Preset `name` with its events moved to t = 3 s, so 300 steps include them."""
    sc = make_scenario(name)
    return dataclasses.replace(
        sc, events=tuple(dataclasses.replace(e, time=3.0) for e in sc.events)
    )


def layout(sc, seed: int):
    if sc.layout is not None:
        start, _, obstacles = sample_layout(sc, np.random.default_rng(seed))
        return start, obstacles
    return np.array(sc.start, dtype=float), np.array(sc.obstacles, dtype=float).reshape(-1, 3)


def assert_same_state(single, team, step: int) -> None:
    for field in FIELDS:
        a, b = getattr(single, field), getattr(team, field)
        assert np.array_equal(np.isnan(a), np.isnan(b)), f"{field} NaN pattern at step {step}"
        np.testing.assert_allclose(
            np.nan_to_num(b), np.nan_to_num(a), rtol=0, atol=TOLERANCE, err_msg=f"step {step}"
        )
    assert single.time == team.time
    assert np.array_equal(single.robot_alive, team.robot_alive)
    assert single.contact == team.contact
    assert team.clearance == pytest.approx(single.clearance, abs=TOLERANCE)


MIXED_EVENTS = (
    RobotFailure(time=2.0, robot=1, mode="detach"),
    Disturbance(time=3.0, dx=0.1, impulse=(2.0, -1.0)),
    RobotFailure(time=4.0, robot=0, mode="unpowered"),
)
"""A middle robot detached, an impulse and an unpowered robot within 300 steps."""


@pytest.mark.parametrize(
    ("name", "traction"),
    [(name, "coulomb") for name in ("exp1", "hw-disturbance", "hw-failure", "random", "mixed")]
    + [("random", "slip"), ("mixed", "slip")],
)
def test_each_team_reproduces_the_single_world(name: str, traction: str) -> None:
    """Three teams on different layouts and commands each match their own single world."""
    if name == "mixed":
        sc = make_scenario("hw-obstacles", events=MIXED_EVENTS, traction=traction)
    else:
        sc = dataclasses.replace(early_events(name), traction=traction)
    n_teams, steps = 3, 300
    batch = BatchWorld([sc] * n_teams)
    singles = []
    for b in range(n_teams):
        start, obstacles = layout(sc, seed=b)
        batch.reset_team(b, start, obstacles)
        singles.append(World(sc, start, obstacles))
    rng = np.random.default_rng(7)
    for step in range(steps):
        wheels = rng.uniform(0.0, 1.0, (n_teams, sc.n_robots, 2)) * sc.robot.max_wheel_speed
        batch.step(wheels)
        state = batch.state()
        for b, world in enumerate(singles):
            world.step(wheels[b].copy())
            assert_same_state(world.state(), state.team(b), step)
    if sc.events:
        assert any(isinstance(e, RobotFailure | Disturbance) for e in sc.events)
    assert batch.cross_team_pairs() == 0


@pytest.mark.parametrize(
    ("name", "traction"), [("hw-failure", "coulomb"), ("random", "coulomb"), ("hw-failure", "slip")]
)
def test_a_team_resets_while_the_others_go_on(name: str, traction: str) -> None:
    """Team 1 restarts every 8 steps (enough to sweep the joint placeholders), on a new layout
    each time where the preset has random layouts; team 0 goes on."""
    sc = dataclasses.replace(early_events(name), traction=traction)
    batch = BatchWorld([sc] * 2)
    start, obstacles = layout(sc, 0)
    for b in range(2):
        batch.reset_team(b, start, obstacles)
    first = World(sc, start, obstacles)
    wheels = np.full((2, sc.n_robots, 2), 0.5 * sc.robot.max_wheel_speed)
    sweeps = 0
    for step in range(160):
        if step % 8 == 0:
            before = batch._keeper_of(1).placeholders
            start_1, obstacles_1 = layout(sc, step)
            batch.reset_team(1, start_1, obstacles_1)
            sweeps += batch._keeper_of(1).placeholders < before
            second = World(sc, start_1, obstacles_1)
        batch.step(wheels)
        first.step(wheels[0].copy())
        second.step(wheels[1].copy())
        state = batch.state()
        assert_same_state(first.state(), state.team(0), step)
        assert_same_state(second.state(), state.team(1), step)
    assert sweeps > 0
    if sc.events:
        assert not state.robot_alive[0, 3] and state.robot_alive[1].all()


@pytest.mark.parametrize("traction", ["coulomb", "slip"])
def test_a_sharded_batch_is_the_one_space_batch_bit_for_bit(traction: str) -> None:
    """Five teams in three spaces (2, 2, 1 teams) against the same five in one space: obstacle
    contacts, a detach, a disturbance, team 3 restarting every 25 steps; every measurement
    equal to the last bit."""
    sc = make_scenario("hw-obstacles", events=MIXED_EVENTS, traction=traction)
    n_teams = 5
    worlds = [BatchWorld([sc] * n_teams, teams_per_space=k) for k in (n_teams, 2)]
    assert [len(w.spaces) for w in worlds] == [1, 3]
    assert worlds[1].space_of(3) is worlds[1].spaces[1]
    for world in worlds:
        for b in range(n_teams):
            world.reset_team(b, *layout(sc, b))
    rng = np.random.default_rng(1)
    contacts = 0
    for step in range(120):
        if step % 25 == 24:
            for world in worlds:
                world.reset_team(3, *layout(sc, step))
        wheels = rng.uniform(0.0, 1.0, (n_teams, sc.n_robots, 2)) * sc.robot.max_wheel_speed
        for world in worlds:
            world.step(wheels)
        one, sharded = (world.state() for world in worlds)
        for field in dataclasses.fields(one):
            a, b = getattr(one, field.name), getattr(sharded, field.name)
            assert a.tobytes() == b.tobytes(), f"{field.name} at step {step}"
        contacts += int(one.contact.sum())
    assert contacts > 0 and not one.robot_alive.all()
    assert worlds[1].cross_team_pairs() == 0


def test_the_default_split_fits_the_robot_budget() -> None:
    """Whole teams, as many as `ROBOTS_PER_SPACE` robots hold, and at least one per space."""
    four, big = make_scenario("open"), make_scenario("open", n_robots=ROBOTS_PER_SPACE + 1)
    per_space = ROBOTS_PER_SPACE // four.n_robots
    assert len(BatchWorld([four] * (2 * per_space + 1)).spaces) == 3
    assert len(BatchWorld([four] * per_space).spaces) == 1
    assert BatchWorld([big] * 3).teams_per_space == 1
    for value in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="teams_per_space"):
            BatchWorld([four], teams_per_space=value)


def test_no_team_reaches_another_teams_cell() -> None:
    """Teams driving flat out for their whole time limit stay out of each other's boxes."""
    sc = make_scenario("exp1", time_limit=30.0)
    batch = BatchWorld([sc] * 4)
    for b in range(4):
        batch.reset_team(b, *layout(sc, b))
    wheels = np.full((4, sc.n_robots, 2), sc.robot.max_wheel_speed)
    for _ in range(300):
        batch.step(wheels)
    assert batch.cross_team_pairs(margin=0.25 * batch.cell) == 0


@pytest.mark.parametrize("value", [0, -3, 2.0, "4", True, None])
def test_invalid_team_counts_raise(value) -> None:
    with pytest.raises(ValueError, match="num_envs"):
        check_team_count(value)


def test_bad_actions_name_the_team_and_index() -> None:
    actions = np.zeros((4, 8))
    actions[2, 5] = np.nan
    with pytest.raises(ValueError, match=r"team 2 .* index \(5,\)"):
        check_batch_actions(actions, (4, 8))
    actions[2, 5] = 0.0
    actions[3, 0] = -np.inf
    with pytest.raises(ValueError, match=r"team 3 .* index \(0,\)"):
        check_batch_actions(actions, (4, 8))
    with pytest.raises(ValueError, match="shape"):
        check_batch_actions(np.zeros((3, 8)), (4, 8))
    with pytest.raises(ValueError, match="dtype"):
        check_batch_actions(np.array([["a"] * 8] * 4), (4, 8))


def test_teams_must_share_their_shapes() -> None:
    with pytest.raises(ValueError, match="team 1: n_robots"):
        BatchWorld([PRESETS["open"], make_scenario("open", n_robots=3)])
    with pytest.raises(ValueError, match="team 1: traction='slip'"):
        BatchWorld([PRESETS["open"], make_scenario("open", traction="slip")])


def test_wrong_command_shape_raises() -> None:
    sc = PRESETS["open"]
    batch = BatchWorld([sc] * 2)
    for b in range(2):
        batch.reset_team(b, *layout(sc, b))
    with pytest.raises(ValueError, match="wheel_commands"):
        batch.step(np.zeros((1, sc.n_robots, 2)))


def test_copying_a_batch_world_is_refused_clearly() -> None:
    sc = make_scenario("open")
    batch = BatchWorld([sc] * 2)
    for b in range(2):
        batch.reset_team(b, *layout(sc, b))
    batch.step(np.zeros((2, sc.n_robots, 2)))
    for copier in (copy.deepcopy, pickle.dumps):
        with pytest.raises(TypeError, match="cannot be pickled or copied"):
            copier(batch)
