"""The Pymunk world on its own: drive and traction, joints, events, contacts, snapshots.

Tolerances were measured on the default TurtleBot3-like robot (dt = 0.02 s, 5 physics steps
per control period) and are stated where they are used; each leaves a margin of 3-10x over the
largest value measured.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from mrcap_env import PRESETS, make_scenario
from mrcap_env.scenario.config import Disturbance, Noise, RobotFailure, Scenario
from mrcap_env.state import WorldState
from mrcap_env.world.physics import COLLISION_SLOP, GRAVITY, World

NO_OBSTACLES = np.zeros((0, 3))


def make_world(
    scenario: Scenario,
    start: tuple[float, float, float] | None = None,
    obstacles: np.ndarray | None = None,
) -> World:
    """A world at the scenario's start (or `start`) among its obstacles (or `obstacles`)."""
    pose = np.array(scenario.start if start is None else start, dtype=float)
    poles = np.array(scenario.obstacles if obstacles is None else obstacles, dtype=float)
    return World(scenario, pose, poles.reshape(-1, 3))


def run(world: World, wheels: np.ndarray, seconds: float) -> list[WorldState]:
    """Hold wheel speeds (I, 2) [rad/s] for `seconds`; the state after every control period."""
    periods = round(seconds / world.scenario.control_period)
    states = []
    for _ in range(periods):
        world.step(wheels)
        states.append(world.state())
    return states


def full_speed(scenario: Scenario, left: float = 1.0, right: float = 1.0) -> np.ndarray:
    """(I, 2) wheel speeds [rad/s]: fractions `left`, `right` of the limit for every robot."""
    limit = scenario.robot.max_wheel_speed
    return np.tile([left * limit, right * limit], (scenario.n_robots, 1))


def ramp_time(scenario: Scenario) -> float:
    """Time the acceleration limit needs from rest to the wheel speed limit [s]."""
    return scenario.robot.max_wheel_speed / scenario.robot.max_wheel_accel


# Drive and traction ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", PRESETS)
def test_straight_drive_goes_straight(name: str) -> None:
    """Every preset's team, driven straight at full speed from rest at a 0.7 rad heading.

    Measured: lateral slip <= 2e-17 m/s, lateral drift <= 3e-14 m, heading change 0; the
    distance lags the ideal ramp by 2.6 mm (one physics step at full speed). Tolerances:
    1e-6 m/s, 1e-6 m, 1e-9 rad, 5 mm. The noise variants' actuator noise is left out: this is
    the tyres' behaviour.
    """
    scenario = make_scenario(PRESETS[name], noise=Noise())
    heading = 0.7
    world = make_world(scenario, start=(0.0, 0.0, heading), obstacles=NO_OBSTACLES)
    seconds = 4.0
    states = run(world, full_speed(scenario), seconds)
    final = states[-1]
    assert max(np.abs(s.lateral_speed).max() for s in states) < 1e-6
    np.testing.assert_allclose(final.robot_poses[:, 2], heading, atol=1e-9)
    dx, dy = final.payload_pose[:2]
    assert abs(-dx * math.sin(heading) + dy * math.cos(heading)) < 1e-6
    ideal = scenario.robot.max_speed * (seconds - ramp_time(scenario) / 2)
    assert math.hypot(dx, dy) == pytest.approx(ideal, abs=5e-3)


@pytest.mark.parametrize("wheels", [(1.0, 0.6), (-0.3, 0.8), (0.9, -0.2), (1.0, -1.0)])
def test_turning_slip_is_small(wheels: tuple[float, float]) -> None:
    """A lone robot under its payload on tight arcs: sideways slip stays below 5 mm/s.

    Measured: at most 1.8 mm/s, from the payload's centripetal load on the tyres.
    """
    scenario = make_scenario("open", n_robots=1)
    world = make_world(scenario)
    states = run(world, full_speed(scenario, *wheels), 3.0)
    assert max(np.abs(s.lateral_speed).max() for s in states) < 5e-3


def test_pivot_in_place_keeps_position() -> None:
    """Robot 0 spins on the spot under the payload; the rest stand still.

    Measured: robot 0 and the payload move by 0 m (the pin is at the wheel axle's centre).
    Tolerances: 1 mm, 1 mm and 1e-3 rad; the heading follows the wheel kinematics within 2 %.
    """
    scenario = PRESETS["open"]
    world = make_world(scenario)
    start = world.state()
    wheels = np.zeros((scenario.n_robots, 2))
    wheels[0] = full_speed(scenario, -1.0, 1.0)[0]
    seconds = 5.0
    states = run(world, wheels, seconds)
    robot_moved = max(np.hypot(*(s.robot_poses[0, :2] - start.robot_poses[0, :2])) for s in states)
    payload_moved = max(np.hypot(*(s.payload_pose[:2] - start.payload_pose[:2])) for s in states)
    assert robot_moved < 1e-3
    assert payload_moved < 1e-3
    assert abs(states[-1].payload_pose[2] - start.payload_pose[2]) < 1e-3
    spec = scenario.robot
    yaw_rate = 2 * spec.max_speed / spec.track
    expected = yaw_rate * (seconds - ramp_time(scenario) / 2)
    assert states[-1].robot_poses[0, 2] == pytest.approx(expected, rel=0.02)
    np.testing.assert_allclose(states[-1].robot_poses[1:, 2], 0.0, atol=1e-3)


@pytest.mark.parametrize("wheels", [(0.5, 0.5), (1.0, 0.6), (-0.3, 0.8), (1.0, -1.0), (-1, -1)])
def test_wheel_speeds_reach_commands_after_the_ramp(wheels: tuple[float, float]) -> None:
    """Measured wheel speeds (from the body's motion) match the command after the ramp.

    The commands themselves ramp at `max_wheel_accel`. Measured error after the ramp:
    <= 4e-4 rad/s (on arcs, from the slip). Tolerance: 2e-3 rad/s (0.03 % of the limit).
    """
    scenario = make_scenario("open", n_robots=1)
    world = make_world(scenario)
    command = full_speed(scenario, *wheels)
    world.step(command)
    step_change = scenario.robot.max_wheel_accel * scenario.control_period
    np.testing.assert_allclose(np.abs(world.commands), np.minimum(np.abs(command), step_change))
    states = run(world, command, ramp_time(scenario) + 0.5)
    np.testing.assert_allclose(states[-1].robot_commands, command)
    np.testing.assert_allclose(states[-1].robot_wheels, command, atol=2e-3)


def test_team_wheel_speeds_reach_consistent_commands() -> None:
    """A team whose commands agree (all straight) reaches them; measured error 0 rad/s."""
    scenario = make_scenario("hw-obstacles", obstacles=())
    world = make_world(scenario)
    command = full_speed(scenario, 0.7, 0.7)
    states = run(world, command, 2.0)
    np.testing.assert_allclose(states[-1].robot_wheels, command, atol=1e-6)


def test_wheel_commands_are_clipped_to_the_limit() -> None:
    scenario = make_scenario("open", n_robots=1)
    world = make_world(scenario)
    run(world, full_speed(scenario, 3.0, -5.0), 2.0)
    limit = scenario.robot.max_wheel_speed
    np.testing.assert_allclose(world.commands, [[limit, -limit]])


def test_step_rejects_wrong_command_shape() -> None:
    world = make_world(PRESETS["open"])
    with pytest.raises(ValueError, match="shape"):
        world.step(np.zeros(8))


# Events ---------------------------------------------------------------------------------------


def _event(scenario: Scenario, kind: type) -> Disturbance | RobotFailure:
    return next(e for e in scenario.events if isinstance(e, kind))


def test_disturbance_shifts_the_team_at_its_time() -> None:
    """hw-disturbance: the team at rest jumps by the event's (dx, dy) at the event's time."""
    scenario = PRESETS["hw-disturbance"]
    event = _event(scenario, Disturbance)
    world = make_world(scenario)
    start = world.state()
    states = run(world, np.zeros((scenario.n_robots, 2)), event.time + 1.0)
    before = [s for s in states if s.time <= event.time + 1e-9]
    after = [s for s in states if s.time > event.time + 1e-9]
    assert before[-1].time == pytest.approx(event.time)
    shift = np.array([event.dx, event.dy])
    for s in before:
        np.testing.assert_allclose(s.payload_pose[:2], start.payload_pose[:2], atol=1e-9)
    for s in after:
        np.testing.assert_allclose(s.payload_pose[:2], start.payload_pose[:2] + shift, atol=1e-9)
        np.testing.assert_allclose(
            s.robot_poses[:, :2], start.robot_poses[:, :2] + shift, atol=1e-9
        )
        assert s.joint_error.max() < 1e-9


def test_scheduled_events_apply_in_time_order_from_the_next_physics_step() -> None:
    """Events added to a running episode (as the viewer's buttons add them): one due now
    shifts the team in the next control period, a later one at its own time."""
    scenario = PRESETS["open"]
    world = make_world(scenario)
    rest = np.zeros((scenario.n_robots, 2))
    start = run(world, rest, 1.0)[-1].payload_pose[:2]
    now = world.time
    world.schedule(Disturbance(time=now + 0.5, dy=0.2))
    world.schedule(Disturbance(time=now, dx=0.1))
    states = run(world, rest, 1.0)
    for s in states:
        shift = [0.1, 0.2 if s.time > now + 0.5 + 1e-9 else 0.0]
        np.testing.assert_allclose(s.payload_pose[:2], start + shift, atol=1e-9)


def test_detach_failure_removes_the_robot_at_its_time() -> None:
    """hw-failure: robot `event.robot` is detached and removed at the event's time."""
    scenario = PRESETS["hw-failure"]
    event = _event(scenario, RobotFailure)
    world = make_world(scenario)
    bodies = len(world.space.bodies)
    command = full_speed(scenario, 0.0, 0.0)
    states = run(world, command, event.time + 1.0)
    i = event.robot
    for s in states:
        if s.time <= event.time + 1e-9:
            assert s.robot_alive.all() and np.isfinite(s.robot_poses).all()
        else:
            assert not s.robot_alive[i] and np.delete(s.robot_alive, i).all()
            assert np.isnan(s.robot_poses[i]).all()
            assert s.joint_force[i] == 0.0 and s.joint_error[i] == 0.0
            assert np.all(s.robot_wheels[i] == 0.0) and np.all(s.robot_commands[i] == 0.0)
    assert len(world.space.bodies) == bodies - 2  # the robot and its control body
    survivors = run(world, full_speed(scenario), 3.0)
    assert survivors[-1].payload_pose[0] > states[-1].payload_pose[0] + 0.3
    assert max(s.joint_error.max() for s in survivors) < 2e-3


def _pivot_robot(scenario: Scenario, robot: int) -> np.ndarray:
    wheels = np.zeros((scenario.n_robots, 2))
    wheels[robot] = full_speed(scenario, -1.0, 1.0)[robot]
    return wheels


@pytest.mark.parametrize("fails", [False, True])
def test_unpowered_robot_stays_attached_but_no_longer_drives(fails: bool) -> None:
    """After an `unpowered` failure a robot commanded to pivot stays put (the control case
    without the failure turns by more than a radian); it is still pinned to the payload."""
    events = (RobotFailure(time=1.0, robot=3, mode="unpowered"),) if fails else ()
    scenario = make_scenario("open", events=events)
    world = make_world(scenario)
    rest = run(world, np.zeros((scenario.n_robots, 2)), 1.5)
    heading = rest[-1].robot_poses[3, 2]
    states = run(world, _pivot_robot(scenario, 3), 2.0)
    turned = abs(states[-1].robot_poses[3, 2] - heading)
    if not fails:
        assert turned > 1.0
        return
    assert turned < 1e-6
    for s in states:
        assert not s.robot_alive[3] and np.isfinite(s.robot_poses[3]).all()
        assert np.all(s.robot_commands[3] == 0.0)
        assert np.abs(s.robot_wheels[3]).max() < 1e-6
    # Still attached: the others drag it along, pinned to its attachment point.
    dragged = run(world, full_speed(scenario), 3.0)
    moved = dragged[-1].robot_poses[3, :2] - states[-1].robot_poses[3, :2]
    assert moved[0] > 0.3
    assert max(s.joint_error[3] for s in dragged) < 2e-3


@pytest.mark.parametrize("heading", [0.0, math.pi / 2])
def test_impulse_changes_the_payload_velocity(heading: float) -> None:
    """A world-frame impulse J along +x on a team at rest: right after it the whole team moves
    at J / M - mu g dt (the tyres' friction takes mu g M dt in that physics step) along +x,
    whatever the payload's heading, with the pins intact.

    Measured: speed within 1e-5 of the formula, sideways 2e-6 m/s (the solver's iteration
    order). Tolerances: 1e-3 relative, 2e-5 m/s, 1e-4 m joint error.
    """
    impulse = 5.0
    scenario = make_scenario(
        "open",
        control_period=PRESETS["open"].dt,
        events=(Disturbance(time=0.5, impulse=(impulse, 0.0)),),
    )
    world = make_world(scenario, start=(0.0, 0.0, heading))
    states = run(world, np.zeros((scenario.n_robots, 2)), 1.0)
    hit = next(s for s in states if s.time > 0.5 + 1e-9)
    assert all(np.all(s.payload_twist == 0.0) for s in states if s.time <= 0.5 + 1e-9)
    mass = scenario.payload_mass + scenario.n_robots * scenario.robot.mass
    expected = impulse / mass - scenario.friction * GRAVITY * scenario.dt
    assert hit.payload_twist[0] == pytest.approx(expected, rel=1e-3)
    assert abs(hit.payload_twist[1]) < 2e-5
    assert max(s.joint_error.max() for s in states) < 1e-4
    assert states[-1].payload_pose[0] > 0.005 and abs(states[-1].payload_pose[1]) < 1e-5


# Contacts and clearance -----------------------------------------------------------------------


@pytest.mark.parametrize("heading", [0.0, math.pi / 2])
def test_clearance_matches_hand_computation(heading: float) -> None:
    """One robot under a 1.0 x 0.5 m payload; the nearest obstacle faces a payload corner."""
    scenario = make_scenario("open", n_robots=1, payload_size=(1.0, 0.5))
    obstacles = np.array([[2.0, 1.0, 0.1], [0.0, -2.5, 0.2]])
    world = make_world(scenario, start=(0.0, 0.0, heading), obstacles=obstacles)
    half = (0.5, 0.25) if heading == 0.0 else (0.25, 0.5)
    corner_gap = math.hypot(2.0 - half[0], 1.0 - half[1]) - 0.1
    face_gap = 2.5 - half[1] - 0.2
    state = world.state()
    assert state.clearance == pytest.approx(min(corner_gap, face_gap), abs=1e-12)
    assert not state.contact


def test_clearance_without_obstacles_is_infinite() -> None:
    state = make_world(PRESETS["open"]).state()
    assert state.clearance == math.inf and not state.contact


def test_driving_into_a_pole_is_a_contact_and_stops_the_team() -> None:
    """Measured: 1 mm overlap at most (the pole is 0.05 m thin); the team does not pass it."""
    pole = np.array([[2.0, 0.0, 0.05]])
    scenario = make_scenario("open", obstacles=tuple(map(tuple, pole)))
    world = make_world(scenario)
    states = run(world, full_speed(scenario), 8.0)
    touching = [s for s in states if s.contact]
    assert touching and touching[0].clearance <= 1e-3
    assert min(s.clearance for s in states) <= 0.0
    assert min(s.clearance for s in states) > -5e-3
    front = scenario.payload_extent[0] / 2
    assert states[-1].payload_pose[0] < pole[0, 0] - pole[0, 2] - front + 5e-3


def test_an_overlap_is_pushed_out() -> None:
    """A shift that puts a pole 3 cm into the payload is resolved to Pymunk's slop (1 mm).

    With Pymunk's default slop of 0.1 (pixels, read as metres) the overlap stayed at 3 cm.
    """
    scenario = make_scenario(
        "open",
        n_robots=1,
        payload_size=(1.0, 0.5),
        obstacles=((1.6, 0.0, 0.05),),
        events=(Disturbance(time=0.5, dx=1.08),),
    )
    world = make_world(scenario)
    states = run(world, np.zeros((1, 2)), 3.0)
    shifted = next(s for s in states if s.time > 0.5 + 1e-9)
    assert shifted.clearance < -0.01
    assert states[-1].clearance > -2 * COLLISION_SLOP


# Determinism and snapshots --------------------------------------------------------------------


def _commands(scenario: Scenario, periods: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    limit = scenario.robot.max_wheel_speed
    return rng.uniform(-limit, limit, (periods, scenario.n_robots, 2))


def _state_bytes(state: WorldState) -> bytes:
    fields = (
        state.payload_pose,
        state.payload_twist,
        state.robot_poses,
        state.robot_wheels,
        state.robot_commands,
        state.joint_force,
        state.lateral_speed,
        state.joint_error,
    )
    return (
        b"".join(np.ascontiguousarray(f).tobytes() for f in fields)
        + repr((state.time, state.clearance, state.contact)).encode()
    )


def test_same_commands_give_bitwise_identical_worlds() -> None:
    scenario = make_scenario(
        "hw-failure",
        events=(
            Disturbance(time=2.0, dy=0.1, impulse=(1.0, -2.0)),
            RobotFailure(time=4.0, robot=1, mode="unpowered"),
            RobotFailure(time=6.0, robot=3, mode="detach"),
        ),
    )
    worlds = [make_world(scenario), make_world(scenario)]
    for command in _commands(scenario, 100, seed=7):
        for world in worlds:
            world.step(command)
        assert _state_bytes(worlds[0].state()) == _state_bytes(worlds[1].state())


def test_world_pickles_after_a_detach() -> None:
    """A snapshot continues like the original, but only approximately: Pymunk does not store
    the solver's accumulated impulses (its warm start). Measured after 1 s of a turn: 2e-17 m;
    tolerance 1e-6 m. (Under commands that make the robots fight, it drifts faster.)"""
    scenario = make_scenario("open", events=(RobotFailure(time=0.5, robot=2),))
    world = make_world(scenario)
    run(world, full_speed(scenario, 0.5, 0.6), 1.0)
    copy = pickle.loads(pickle.dumps(world))
    assert len(copy.space.bodies) == len(world.space.bodies)
    run(world, full_speed(scenario, 0.5, 0.6), 1.0)
    run(copy, full_speed(scenario, 0.5, 0.6), 1.0)
    a, b = world.state(), copy.state()
    np.testing.assert_allclose(b.payload_pose, a.payload_pose, atol=1e-6)
    np.testing.assert_allclose(b.robot_poses, a.robot_poses, atol=1e-6)
    assert np.isnan(b.robot_poses[2]).all()


def test_fail_robot_rejects_an_unknown_mode() -> None:
    with pytest.raises(ValueError, match="mode"):
        make_world(PRESETS["open"]).fail_robot(0, "exploded")
