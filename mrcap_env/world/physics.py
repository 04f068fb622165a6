"""The Pymunk world: a payload pinned on differential-drive robots among static poles.

This is the only module that imports pymunk. Top view, no gravity, SI units.

Ground contact is the scenario's tyre model (`mrcap_env.world.traction`: `coulomb`, the
default, ties each robot to a kinematic control body by friction joints; `slip` pushes each
wheel in proportion to its slip), driven at every physics step.

Speed: the control bodies (with slip tyres, the robots' forces) are set at every physics step
from the robots' current headings, in one `pymunk.batch` read and one write; the body rows of
robots and control bodies are slices of those buffers while no robot has been removed. Wheel
speeds are converted to (v, omega) only while the acceleration ramp is still moving them.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pymunk.batch

from mrcap_env import kinematics
from mrcap_env.noise import Actuators, unicycle
from mrcap_env.scenario.config import Disturbance, RobotFailure, Scenario
from mrcap_env.state import WorldState
from mrcap_env.world.traction import GRAVITY, grip_limit, traction_model

__all__ = ["COLLISION_SLOP", "CONTACT_DISTANCE", "GRAVITY", "World", "grip_limit", "robot_parts"]

COLLISION_SLOP = 1e-3
"""Overlap Pymunk tolerates between touching shapes [m] (its default, 0.1, is in pixels)."""

CONTACT_DISTANCE = 1e-3
"""Clearance at or below which a body counts as touching an obstacle [m]."""

_TEAM_GROUP = 1
_Fields = pymunk.batch.BodyFields
_POSE_TWIST = _Fields.POSITION | _Fields.ANGLE | _Fields.VELOCITY | _Fields.ANGULAR_VELOCITY
"""Rows of x, y, angle, vx, vy, omega."""
_HEADING_TWIST = _Fields.ANGLE | _Fields.VELOCITY | _Fields.ANGULAR_VELOCITY
"""Rows of angle, vx, vy, omega."""
_TWIST = _Fields.VELOCITY | _Fields.ANGULAR_VELOCITY
"""Rows of vx, vy, omega."""
_HEADING_TWIST_FORCE = _HEADING_TWIST | _Fields.FORCE | _Fields.TORQUE
"""Rows of angle, vx, vy, omega, fx, fy, torque."""
_FORCE = _Fields.FORCE | _Fields.TORQUE
"""Rows of fx, fy, torque."""

Index = slice | np.ndarray


def _batch_columns(fields: pymunk.batch.BodyFields, names: tuple[str, ...]) -> np.ndarray | None:
    """Where each named value sits in a `pymunk.batch` row of `fields`, or None if in order.

    The experimental batch module orders a row's values differently between Pymunk releases
    (7.3 puts the position first, 7.4 the angle), so the order is read off a probe body.
    """
    probe = {"x": 11.0, "y": 12.0, "angle": 13.0, "vx": 14.0, "vy": 15.0, "omega": 16.0,
             "fx": 17.0, "fy": 18.0, "torque": 19.0}  # fmt: skip
    space = pymunk.Space()
    body = pymunk.Body(1.0, 1.0)
    body.position = (probe["x"], probe["y"])
    body.angle = probe["angle"]
    body.velocity = (probe["vx"], probe["vy"])
    body.angular_velocity = probe["omega"]
    body.force = (probe["fx"], probe["fy"])
    body.torque = probe["torque"]
    space.add(body, pymunk.Circle(body, 1.0))
    buffer = pymunk.batch.Buffer()
    pymunk.batch.get_space_bodies(space, fields, buffer)
    row = np.frombuffer(buffer.float_buf(), dtype=np.float64)
    columns = np.array([int(np.flatnonzero(row == probe[name])[0]) for name in names])
    return None if np.array_equal(columns, np.arange(len(names))) else columns


_POSE_TWIST_COLUMNS = _batch_columns(_POSE_TWIST, ("x", "y", "angle", "vx", "vy", "omega"))
_HEADING_TWIST_COLUMNS = _batch_columns(_HEADING_TWIST, ("angle", "vx", "vy", "omega"))
_TWIST_COLUMNS = _batch_columns(_TWIST, ("vx", "vy", "omega"))
_HEADING_TWIST_FORCE_COLUMNS = _batch_columns(
    _HEADING_TWIST_FORCE, ("angle", "vx", "vy", "omega", "fx", "fy", "torque")
)
_FORCE_COLUMNS = _batch_columns(_FORCE, ("fx", "fy", "torque"))

_LEFT_RIGHT = np.array([-1.0, 1.0])
"""Signs of the yaw term in the left and right wheel speeds."""


def _as_index(rows: list[int] | np.ndarray) -> Index:
    """`rows` as a slice when they are evenly spaced (basic indexing is cheaper), else an array."""
    rows = np.asarray(rows, dtype=int)
    if len(rows) == 0:
        return rows
    if len(rows) == 1:
        return slice(int(rows[0]), int(rows[0]) + 1)
    step = int(rows[1] - rows[0])
    if step > 0 and np.array_equal(rows, rows[0] + step * np.arange(len(rows))):
        return slice(int(rows[0]), int(rows[-1]) + 1, step)
    return rows


def _norm(xy: np.ndarray) -> np.ndarray:
    """Row lengths of (N, 2) vectors: `np.linalg.norm(xy, axis=1)` without its overhead."""
    return np.sqrt(np.add.reduce(xy * xy, axis=1))


def robot_parts(
    scenario: Scenario,
    payload: pymunk.Body,
    offset: np.ndarray,
    position: tuple[float, float],
    heading: float,
    load: float,
    team: pymunk.ShapeFilter,
) -> tuple:
    """One robot's Pymunk objects, not yet in a space: (body, shape, pin, control, *traction),
    the traction joints those of the scenario's tyre model (none for `slip`).

    The body sits at `position` [m] facing `heading` [rad], pinned to the payload at `offset`
    (payload frame, m); `load` [N] is the traction force limit of its tyres.
    """
    robot = scenario.robot
    body = pymunk.Body(robot.mass, pymunk.moment_for_box(robot.mass, (robot.length, robot.width)))
    body.angle = heading
    body.position = position
    shape = pymunk.Poly.create_box(body, (robot.length, robot.width))
    shape.filter = team
    pin = pymunk.PivotJoint(payload, body, tuple(offset), (0.0, 0.0))
    pin.max_force = scenario.joint_max_force
    pin.collide_bodies = False
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    control.position = body.position
    traction = traction_model(scenario.traction).joints(scenario, control, body, load)
    return body, shape, pin, control, *traction


class World:
    """One episode's physics: built fresh from a scenario and a start pose at every reset.

    Args:
        scenario: Team, payload, traction and time step.
        start: (3,) payload start pose x [m], y [m], heading [rad]; robots face the same way.
        obstacles: (M, 3) static circles x [m], y [m], radius [m].
        rng: The actuators' generator (`mrcap_env.noise.noise_generators`); needed when the
            scenario's noise acts on the wheels, ignored otherwise.
    """

    def __init__(
        self,
        scenario: Scenario,
        start: np.ndarray,
        obstacles: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.scenario = scenario
        self.obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        if scenario.checks != "physical":
            scenario.check_physical(start, self.obstacles)
        robot = scenario.robot
        n = scenario.n_robots
        self.offsets = scenario.formation_offsets
        self.time = 0.0
        self._pending = sorted(scenario.events, key=lambda e: e.time)
        self.alive = np.ones(n, dtype=bool)
        self.attached = np.ones(n, dtype=bool)
        self.commands = np.zeros((n, 2))
        self._peak_force = np.zeros(n)

        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = 20
        space.collision_slop = COLLISION_SLOP
        self.space = space
        team = pymunk.ShapeFilter(group=_TEAM_GROUP)

        length, width = scenario.payload_extent
        payload = pymunk.Body(
            scenario.payload_mass, pymunk.moment_for_box(scenario.payload_mass, (length, width))
        )
        payload.angle = float(start[2])
        payload.position = (float(start[0]), float(start[1]))
        payload_shape = pymunk.Poly.create_box(payload, (length, width))
        payload_shape.filter = team
        space.add(payload, payload_shape)
        self.payload = payload

        load = grip_limit(scenario)
        self._traction = traction_model(scenario.traction)
        self._by_force = self._traction.acts_on == "robot_force"
        self._tyres = self._traction.constants(scenario)
        self.robots: list[pymunk.Body] = []
        self.controls: list[pymunk.Body] = []
        self.pins: list[pymunk.PivotJoint] = []
        self._robot_parts: list[tuple] = []
        for offset in self.offsets:
            parts = robot_parts(scenario, payload, offset, payload.local_to_world(tuple(offset)),
                                float(start[2]), load, team)  # fmt: skip
            space.add(*parts)
            self.robots.append(parts[0])
            self.controls.append(parts[3])
            self.pins.append(parts[2])
            self._robot_parts.append(parts)

        self._obstacle_shapes = []
        for x, y, r in self.obstacles:
            circle = pymunk.Circle(space.static_body, float(r), (float(x), float(y)))
            circle.friction = 0.5
            space.add(circle)
            self._obstacle_shapes.append(circle)
        payload_shape.friction = 0.5

        # Constants of the drive and the measurements.
        self._max_wheel_speed = robot.max_wheel_speed
        self._max_change = robot.max_wheel_accel * scenario.dt
        self._half_track = robot.track / 2
        half_robot = np.array([robot.length, robot.width]) / 2.0
        half_payload = np.asarray(scenario.payload_extent) / 2.0
        self._box_halves = np.vstack([half_payload, np.tile(half_robot, (n, 1))])[:, None, :]
        self._actuators = None
        if scenario.noise.actuates:
            if rng is None:
                raise ValueError("World: scenario.noise acts on the wheels, so pass rng")
            self._actuators = Actuators(scenario.noise, n, robot.wheel_radius, scenario.dt, rng)
        self._index_bodies()

    # Batched access to body data --------------------------------------------------------------

    def _index_bodies(self) -> None:
        """Map robots and control bodies to rows of the batch buffers (after any removal)."""
        probe = pymunk.batch.Buffer()
        pymunk.batch.get_space_bodies(self.space, pymunk.batch.BodyFields.BODY_ID, probe)
        order = np.frombuffer(probe.int_buf(), dtype=np.uintp)
        ids = {int(body_id): row for row, body_id in enumerate(order)}
        self._n_bodies = len(ids)
        self._payload_row = ids[self.payload.id]
        live = np.flatnonzero(self.attached)
        self._live = _as_index(live)
        self._n_live = len(live)
        self._all_attached = bool(self.attached.all())
        self._robot_rows = _as_index([ids[self.robots[i].id] for i in live])
        self._control_rows = _as_index([ids[self.controls[i].id] for i in live])
        self._live_pins = [self.pins[i] for i in live]
        self._box_index = _as_index(np.concatenate([[0], live + 1]))
        self._buffer = pymunk.batch.Buffer()
        self._drive_values = np.zeros((self._n_bodies, 3))
        """Control velocities vx, vy, omega per body row (or, for a tyre model acting on the
        robots, forces fx, fy, torque)."""
        columns = _FORCE_COLUMNS if self._by_force else _TWIST_COLUMNS
        self._drive_raw = self._drive_values if columns is None else np.zeros((self._n_bodies, 3))
        """The same in the order `pymunk.batch` writes them."""
        self._drive_buffer = pymunk.batch.Buffer()
        self._drive_buffer.set_float_buf(self._drive_raw.reshape(-1))
        self._impulses = np.zeros((self.scenario.substeps, len(live)))
        """Joint impulses of the current control period's physics steps [N s]."""
        self._update_drive_status()

    def _update_drive_status(self) -> None:
        """Refresh what the drive needs to know about dead robots and the commands."""
        self._unpowered = ~self.alive[self._live]
        self._any_unpowered = bool(self._unpowered.any())
        self._all_alive = bool(self.alive.all())
        self._set_speeds()

    def _set_speeds(self) -> None:
        """Forward speed v [m/s] and yaw rate omega [rad/s] of every attached robot's wheels."""
        wheels = self.commands[self._live]
        r, track = self.scenario.robot.wheel_radius, self.scenario.robot.track
        self._v, self._omega = kinematics.wheels_to_unicycle(wheels, r, track)

    def _read(
        self,
        fields: pymunk.batch.BodyFields = _POSE_TWIST,
        width: int = 6,
        columns: np.ndarray | None = _POSE_TWIST_COLUMNS,
    ) -> np.ndarray:
        """(bodies, width) rows of the given body fields (default x, y, angle, vx, vy, omega)."""
        self._buffer.clear()
        pymunk.batch.get_space_bodies(self.space, fields, self._buffer)
        rows = np.frombuffer(self._buffer.float_buf(), dtype=np.float64).reshape(-1, width)
        return rows if columns is None else rows[:, columns]

    def _drive(self) -> None:
        """Drive the tyres (the scenario's `TractionModel`) from the robots' headings and
        wheel commands: set every control body's velocity or add every robot's force."""
        if self._by_force:  # the payload keeps any force an event gave it
            rows = self._read(_HEADING_TWIST_FORCE, 7, _HEADING_TWIST_FORCE_COLUMNS)
            fields, columns, kept = _FORCE, _FORCE_COLUMNS, rows[:, 4:]
        else:
            rows = self._read(_HEADING_TWIST, 4, _HEADING_TWIST_COLUMNS)
            fields, columns, kept = _TWIST, _TWIST_COLUMNS, rows[:, 1:]
        values = self._drive_values
        values[:] = kept
        robot = rows[self._robot_rows]
        twist = robot[:, 1:4] if self._traction.reads_twist(self._any_unpowered) else None
        out = self._traction.drive(
            robot[:, 0], twist, self._v, self._omega, self._unpowered, self._tyres
        )
        if self._by_force:
            values[self._robot_rows] += out
        else:
            values[self._control_rows] = out
        if columns is not None:
            self._drive_raw[:, columns] = values
        pymunk.batch.set_space_bodies(self.space, fields, self._drive_buffer)

    # Stepping ---------------------------------------------------------------------------------

    def step(self, wheel_commands: np.ndarray) -> None:
        """Hold wheel commands (I, 2) [rad/s] for one control period.

        Commands are clipped to the wheel speed limit and rate-limited by the wheel
        acceleration limit at every physics step; a failed robot's commands are zero. The
        joint forces of the state that follows are the peaks over the period's physics steps.
        The commands must be finite (the env validates its actions; this loop does not).
        """
        commands = self.commands
        if np.shape(wheel_commands) != commands.shape:
            raise ValueError(
                f"wheel_commands must have shape {commands.shape}, got {np.shape(wheel_commands)}"
            )
        limit = self._max_wheel_speed
        target = np.minimum(np.maximum(wheel_commands, -limit), limit)
        if not self._all_alive:
            target[~self.alive] = 0.0
        space, dt, max_change = self.space, self.scenario.dt, self._max_change
        ramping = not (commands == target).all()
        self._peak_force[:] = 0.0
        impulses, first = self._impulses, 0
        actuators = self._actuators
        if actuators is not None:
            actuators.new_period()
        for k in range(len(impulses)):
            if self._pending and self._pending[0].time <= self.time + 1e-9:
                self._fold_impulses(impulses[first:k])
                self._apply_events()
                impulses, first = self._impulses, k
                target[~self.alive] = 0.0
                ramping = True
            if ramping:
                commands += np.minimum(np.maximum(target - commands, -max_change), max_change)
                self._set_speeds()
                ramping = not (commands == target).all()
            if actuators is not None:
                wheels = actuators.wheel_speeds(commands)[self._live]
                radii = actuators.radii[self._live]
                self._v, self._omega = unicycle(wheels, radii, self.scenario.robot.track)
            if self._n_live:
                self._drive()
            space.step(dt)
            self.time += dt
            impulses[k] = [pin.impulse for pin in self._live_pins]
        self._fold_impulses(impulses[first:])

    def _fold_impulses(self, impulses: np.ndarray) -> None:
        """Fold joint impulses (physics steps, attached robots) into the peak forces [N]."""
        if len(impulses) and self._n_live:
            peak = impulses.max(axis=0) / self.scenario.dt
            self._peak_force[self._live] = np.maximum(self._peak_force[self._live], peak)

    def _apply_events(self) -> None:
        while self._pending and self._pending[0].time <= self.time + 1e-9:
            event = self._pending.pop(0)
            if isinstance(event, Disturbance):
                self._shift_team(event.dx, event.dy)
                if any(event.impulse):
                    # As a force over the next physics step: a velocity set between steps
                    # would move the payload away from its pins before they can react.
                    force = (
                        event.impulse[0] / self.scenario.dt,
                        event.impulse[1] / self.scenario.dt,
                    )
                    self.payload.apply_force_at_world_point(force, self.payload.position)
            elif isinstance(event, RobotFailure):
                self.fail_robot(event.robot, event.mode)

    def _shift_team(self, dx: float, dy: float) -> None:
        for body in [self.payload, *self.robots, *self.controls]:
            if body.space is not None:
                x, y = body.position
                body.position = (x + dx, y + dy)
        self.space.reindex_shapes_for_body(self.payload)

    def fail_robot(self, index: int, mode: str) -> None:
        """Detach and remove robot `index`, or leave it attached with unpowered wheels."""
        if mode not in ("detach", "unpowered"):
            raise ValueError(f"fail_robot mode={mode!r}: must be 'detach' or 'unpowered'")
        if not self.alive[index]:
            return
        self.alive[index] = False
        self.commands[index] = 0.0
        if mode == "detach":
            self.attached[index] = False
            self.space.remove(*self._robot_parts[index])
            self._index_bodies()
        else:
            self._update_drive_status()

    # Measurements -----------------------------------------------------------------------------

    def state(self) -> WorldState:
        """Measure everything the envs, metrics and renderer need."""
        rows = self._read()
        spec = self.scenario.robot
        p = rows[self._payload_row]
        payload_pose = p[:3].copy()
        payload_twist = p[3:6].copy()
        r = rows[self._robot_rows]
        cos, sin = np.cos(r[:, 2]), np.sin(r[:, 2])
        vx, vy, omega = r[:, 3], r[:, 4], r[:, 5]
        forward = vx * cos + vy * sin
        turn = omega * self._half_track
        heading = payload_pose[2]
        c, s = math.cos(heading), math.sin(heading)
        anchors = payload_pose[:2] + self.offsets[self._live] @ np.array([[c, -s], [s, c]]).T
        poses = self._scatter(r[:, :3], np.nan)
        lateral = self._scatter(-vx * sin + vy * cos)
        wheels = self._scatter((forward[:, None] + turn[:, None] * _LEFT_RIGHT) / spec.wheel_radius)
        joint_error = self._scatter(_norm(anchors - r[:, :2]))
        clearance = self._clearance(payload_pose, r)
        return WorldState(
            time=self.time,
            payload_pose=payload_pose,
            payload_twist=payload_twist,
            robot_poses=poses,
            robot_wheels=wheels,
            robot_commands=self.commands.copy(),
            robot_alive=self.alive.copy(),
            lateral_speed=lateral,
            joint_force=self._peak_force.copy(),
            joint_error=joint_error,
            clearance=clearance,
            contact=clearance <= CONTACT_DISTANCE,
        )

    def _scatter(self, values: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Per-robot rows from the attached robots' rows; `fill` for detached robots."""
        if self._all_attached:
            return values.copy() if values.base is not None else values
        out = np.full((self.scenario.n_robots, *values.shape[1:]), fill)
        out[self._live] = values
        return out

    def _clearance(self, payload_pose: np.ndarray, robot_rows: np.ndarray) -> float:
        """Smallest distance from the payload or any robot rectangle to any obstacle [m]."""
        if len(self.obstacles) == 0:
            return float("inf")
        poses = np.vstack([payload_pose, robot_rows[:, :3]])
        halves = self._box_halves[self._box_index]
        delta = self.obstacles[None, :, :2] - poses[:, None, :2]
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        local = np.stack(
            [c * delta[..., 0] + s * delta[..., 1], -s * delta[..., 0] + c * delta[..., 1]], axis=-1
        )
        outside = np.maximum(np.abs(local) - halves, 0.0)
        return float((np.linalg.norm(outside, axis=-1) - self.obstacles[None, :, 2]).min())

    # Pickling: the batch buffers are C memory; rebuild them after loading.

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in ("_buffer", "_drive_buffer", "_drive_values", "_drive_raw", "_impulses"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._index_bodies()
