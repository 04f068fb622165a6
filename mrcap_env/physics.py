"""The Pymunk world: a payload pinned on differential-drive robots among static poles.

This is the only module that imports pymunk. Top view, no gravity, SI units.

Ground contact follows Pymunk's tank pattern: each robot has a kinematic control body that
moves with the velocity its wheels command, tied to the robot by a `PivotJoint` (traction
force) and a `GearJoint` (traction torque), both with `max_bias = 0` so they act as friction,
not springs. The force limit is mu * (robot mass + payload share) * g, so a robot does not slide
sideways unless something pushes it harder than its tyres can hold.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch

from mrcap_env.config import Disturbance, RobotFailure, Scenario
from mrcap_env.state import WorldState

GRAVITY = 9.81
"""Only used for the tyres' normal load [m/s^2]."""

_TEAM_GROUP = 1
_FIELDS = (pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.ANGLE
           | pymunk.batch.BodyFields.VELOCITY | pymunk.batch.BodyFields.ANGULAR_VELOCITY)
_DRIVE = pymunk.batch.BodyFields.VELOCITY | pymunk.batch.BodyFields.ANGULAR_VELOCITY


class World:
    """One episode's physics: built fresh from a scenario and a start pose at every reset."""

    def __init__(self, scenario: Scenario, start: np.ndarray, obstacles: np.ndarray) -> None:
        self.scenario = scenario
        self.obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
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
        self.space = space
        team = pymunk.ShapeFilter(group=_TEAM_GROUP)

        length, width = scenario.payload_extent
        payload = pymunk.Body(scenario.payload_mass,
                              pymunk.moment_for_box(scenario.payload_mass, (length, width)))
        payload.angle = float(start[2])
        payload.position = (float(start[0]), float(start[1]))
        payload_shape = pymunk.Poly.create_box(payload, (length, width))
        payload_shape.filter = team
        space.add(payload, payload_shape)
        self.payload = payload

        load = (robot.mass + scenario.payload_mass / n) * GRAVITY * scenario.friction
        self.robots: list[pymunk.Body] = []
        self.controls: list[pymunk.Body] = []
        self.pins: list[pymunk.PivotJoint] = []
        self._robot_parts: list[tuple] = []
        for offset in self.offsets:
            body = pymunk.Body(robot.mass,
                               pymunk.moment_for_box(robot.mass, (robot.length, robot.width)))
            body.angle = float(start[2])
            body.position = payload.local_to_world(tuple(offset))
            shape = pymunk.Poly.create_box(body, (robot.length, robot.width))
            shape.filter = team
            pin = pymunk.PivotJoint(payload, body, tuple(offset), (0.0, 0.0))
            pin.max_force = scenario.joint_max_force
            pin.collide_bodies = False
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = body.position
            grip = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
            grip.max_bias = 0.0
            grip.max_force = load
            turn = pymunk.GearJoint(control, body, 0.0, 1.0)
            turn.max_bias = 0.0
            turn.max_force = load * robot.track / 2.0
            space.add(body, shape, pin, control, grip, turn)
            self.robots.append(body)
            self.controls.append(control)
            self.pins.append(pin)
            self._robot_parts.append((body, shape, pin, control, grip, turn))

        self._obstacle_shapes = []
        for x, y, r in self.obstacles:
            circle = pymunk.Circle(space.static_body, float(r), (float(x), float(y)))
            circle.friction = 0.5
            space.add(circle)
            self._obstacle_shapes.append(circle)
        payload_shape.friction = 0.5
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
        self._robot_rows = np.array([ids[self.robots[i].id] for i in live], dtype=int)
        self._control_rows = np.array([ids[self.controls[i].id] for i in live], dtype=int)
        self._live = live
        self._buffer = pymunk.batch.Buffer()
        self._drive_values = np.zeros((self._n_bodies, 3))
        self._drive_buffer = pymunk.batch.Buffer()
        self._drive_buffer.set_float_buf(self._drive_values.reshape(-1))

    def _read(self) -> np.ndarray:
        """(bodies, 6) rows of x, y, angle, vx, vy, omega."""
        self._buffer.clear()
        pymunk.batch.get_space_bodies(self.space, _FIELDS, self._buffer)
        return np.frombuffer(self._buffer.float_buf(), dtype=np.float64).reshape(-1, 6)

    def _drive(self) -> None:
        """Set every control body's velocity from its robot's heading and wheel commands."""
        rows = self._read()
        robot = rows[self._robot_rows]
        values = self._drive_values
        values[:] = rows[:, 3:6]
        wheels = self.commands[self._live]
        r, track = self.scenario.robot.wheel_radius, self.scenario.robot.track
        v = r * (wheels[:, 0] + wheels[:, 1]) / 2.0
        omega = r * (wheels[:, 1] - wheels[:, 0]) / track
        heading = robot[:, 2]
        cos, sin = np.cos(heading), np.sin(heading)
        unpowered = ~self.alive[self._live]
        if unpowered.any():
            # Free-rolling wheels: no longitudinal or yaw force, lateral grip only.
            v = np.where(unpowered, robot[:, 3] * cos + robot[:, 4] * sin, v)
            omega = np.where(unpowered, robot[:, 5], omega)
        values[self._control_rows, 0] = v * cos
        values[self._control_rows, 1] = v * sin
        values[self._control_rows, 2] = omega
        pymunk.batch.set_space_bodies(self.space, _DRIVE, self._drive_buffer)

    # Stepping ---------------------------------------------------------------------------------

    def step(self, wheel_commands: np.ndarray) -> None:
        """Hold wheel commands (I, 2) [rad/s] for one control period.

        Commands are clipped to the wheel speed limit and rate-limited by the wheel
        acceleration limit at every physics step.
        """
        robot = self.scenario.robot
        dt = self.scenario.dt
        target = np.clip(wheel_commands, -robot.max_wheel_speed, robot.max_wheel_speed)
        max_change = robot.max_wheel_accel * dt
        self._peak_force[:] = 0.0
        for _ in range(self.scenario.substeps):
            self._apply_events()
            self.commands += np.clip(target - self.commands, -max_change, max_change)
            self.commands[~self.alive] = 0.0
            self._drive()
            self.space.step(dt)
            self.time += dt
            for i in self._live:
                self._peak_force[i] = max(self._peak_force[i], self.pins[i].impulse / dt)

    def _apply_events(self) -> None:
        while self._pending and self._pending[0].time <= self.time + 1e-9:
            event = self._pending.pop(0)
            if isinstance(event, Disturbance):
                self._shift_team(event.dx, event.dy)
                if any(event.impulse):
                    self.payload.apply_impulse_at_local_point(event.impulse, (0.0, 0.0))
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
        if not self.alive[index]:
            return
        self.alive[index] = False
        self.commands[index] = 0.0
        if mode == "detach":
            self.attached[index] = False
            self.space.remove(*self._robot_parts[index])
            self._index_bodies()

    # Measurements -----------------------------------------------------------------------------

    def state(self) -> WorldState:
        """Measure everything the envs, metrics and renderer need."""
        rows = self._read()
        robot_spec = self.scenario.robot
        n = self.scenario.n_robots
        p = rows[self._payload_row]
        payload_pose = p[:3].copy()
        payload_twist = p[3:6].copy()
        poses = np.zeros((n, 3))
        wheels = np.zeros((n, 2))
        lateral = np.zeros(n)
        joint_error = np.zeros(n)
        r = rows[self._robot_rows]
        live = self._live
        poses[live] = r[:, :3]
        cos, sin = np.cos(r[:, 2]), np.sin(r[:, 2])
        forward = r[:, 3] * cos + r[:, 4] * sin
        lateral[live] = -r[:, 3] * sin + r[:, 4] * cos
        omega = r[:, 5]
        wheels[live, 0] = (forward - omega * robot_spec.track / 2) / robot_spec.wheel_radius
        wheels[live, 1] = (forward + omega * robot_spec.track / 2) / robot_spec.wheel_radius
        c, s = np.cos(payload_pose[2]), np.sin(payload_pose[2])
        anchors = payload_pose[:2] + self.offsets @ np.array([[c, -s], [s, c]]).T
        joint_error[live] = np.linalg.norm(anchors[live] - r[:, :2], axis=1)
        detached = ~self.attached
        poses[detached] = np.nan
        clearance = self._clearance(payload_pose, poses[live])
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
            contact=bool(clearance <= 1e-3),
        )

    def _clearance(self, payload_pose: np.ndarray, robot_poses: np.ndarray) -> float:
        """Smallest distance from the payload or any robot rectangle to any obstacle [m]."""
        if len(self.obstacles) == 0:
            return float("inf")
        robot = self.scenario.robot
        boxes = [(payload_pose, np.asarray(self.scenario.payload_extent) / 2.0)]
        half = np.array([robot.length, robot.width]) / 2.0
        boxes += [(pose, half) for pose in robot_poses]
        poses = np.array([b[0] for b in boxes])
        halves = np.array([b[1] for b in boxes])
        delta = self.obstacles[None, :, :2] - poses[:, None, :2]
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        local = np.stack([c * delta[..., 0] + s * delta[..., 1],
                          -s * delta[..., 0] + c * delta[..., 1]], axis=-1)
        outside = np.maximum(np.abs(local) - halves[:, None, :], 0.0)
        return float((np.linalg.norm(outside, axis=-1) - self.obstacles[None, :, 2]).min())

    # Pickling: the batch buffers are C memory; rebuild them after loading.

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in ("_buffer", "_drive_buffer", "_drive_values"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._index_bodies()
