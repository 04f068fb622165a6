"""Many teams in a few Pymunk spaces: the one world core, of which the single-team
`mrcap_env.world.physics.World` is the case B = 1.

Top view, no gravity, SI units. Ground contact is the scenario's tyre model
(`mrcap_env.world.traction`), driven at every physics step.

Each team (payload, robots, control bodies, joints, obstacle field) sits in its own square
cell of the plane, far enough from every other cell that no team can reach a neighbour within
its time limit, so the broad phase never pairs shapes of two teams. All measurements are
returned in each team's own frame (its cell origin subtracted), so team b behaves as a batch
of one does, up to the rounding of its cell offset (about 1e-12 m; team 0's origin is 0).

The teams are dealt to spaces of at most `ROBOTS_PER_SPACE` robots each (whole teams, in
order: team b in space b // teams_per_space), each stepped in turn. Chipmunk's solver sweeps
every joint of a space 20 times per step; a space of a few hundred robots keeps what those
sweeps touch in the core's cache, where one space of 1024 teams of 4 robots (about 11 MB of
bodies, shapes and joints) would read it from the shared cache or memory at every sweep. The
cells stay where a single space would put them, so a team's numbers do not depend on how the
batch is split.

Per physics step the robots' headings are one NumPy gather and the control bodies' velocities
one scatter (`mrcap_env.world.bodies`), the payload pins' impulses one gather
(`mrcap_env.world.pins`); the wheel-command ramp, the drive, the event checks, the joint-force
peaks and the measurements are NumPy over the batch. Wheel speeds are converted to (v, omega)
only when the commands change (the ramp, a failure, a reset) or a team's actuators are noisy.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np
import pymunk

from mrcap_env.noise import Actuators, unicycle
from mrcap_env.scenario.config import Disturbance, RobotFailure, Scenario
from mrcap_env.state import BatchState
from mrcap_env.world.bodies import BodyMemory
from mrcap_env.world.pins import PinImpulses
from mrcap_env.world.traction import grip_limit, traction_model

COLLISION_SLOP = 1e-3
"""Overlap Pymunk tolerates between touching shapes [m] (its default, 0.1, is in pixels)."""

CONTACT_DISTANCE = 1e-3
"""Clearance at or below which a body counts as touching an obstacle [m]."""

_TEAM_GROUP = 1
_LEFT_RIGHT = np.array([-1.0, 1.0])
"""Signs of the yaw term in the left and right wheel speeds."""

MAX_TEAMS = 4096
"""Most teams of one batch (`num_envs`): resetting a team takes about 5 ms here, so a batch
of this size resets in about 20 s and holds about 0.8 GiB at four robots per team."""
MAX_BATCH_ROBOTS = 65_536
"""Most robots of one batch, over its teams (about 20 KiB of Pymunk bodies, shapes and
joints each, 1.3 GiB in all)."""
ROBOTS_PER_SPACE = 256
"""Robots per Pymunk space, by default: as many whole teams as fit, at least one. Spaces of
128 to 512 robots ran alike and faster per team than one space of 1024 teams (docs/speed.md,
"Why a space holds at most 256 robots")."""

SHAPE_FIELDS = ("n_robots", "n_obstacle_obs", "dt", "control_period", "traction")
"""Scenario fields that must agree across the teams of one batch."""


def check_team_count(num_envs: object) -> int:
    """Return `num_envs` as an int >= 1, or raise ValueError saying what is wrong."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    if num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs}")
    if num_envs > MAX_TEAMS:
        raise ValueError(f"num_envs={num_envs}: at most {MAX_TEAMS} teams per batch (MAX_TEAMS)")
    return int(num_envs)


def check_batch_actions(actions: object, shape: tuple[int, ...]) -> np.ndarray:
    """Return a batch of actions as float64 of `shape` (teams first), or raise ValueError.

    The message names the first team and action index holding NaN or inf.
    """
    array = np.asarray(actions)
    if array.dtype.kind not in "biuf":
        raise ValueError(f"actions must be a real numeric array, got dtype {array.dtype}")
    if array.shape != shape:
        raise ValueError(f"actions must have shape {shape} (teams, ...), got {array.shape}")
    array = array.astype(np.float64)
    finite = np.isfinite(array)
    if not finite.all():
        team, *index = np.argwhere(~finite)[0].tolist()
        raise ValueError(
            f"actions of team {team} contain NaN or inf at index {tuple(index)}: "
            f"{array[team][tuple(index)]}"
        )
    return array


def check_teams_per_space(teams_per_space: object) -> int:
    """Return `teams_per_space` as an int >= 1, or raise ValueError saying what is wrong."""
    if isinstance(teams_per_space, bool) or not isinstance(teams_per_space, int | np.integer):
        raise ValueError(f"teams_per_space must be an integer >= 1, got {teams_per_space!r}")
    if teams_per_space < 1:
        raise ValueError(f"teams_per_space must be an integer >= 1, got {teams_per_space}")
    return int(teams_per_space)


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


def new_space() -> pymunk.Space:
    """An empty Pymunk space with the world's settings (20 solver iterations, 1 mm slop)."""
    space = pymunk.Space()
    space.gravity = (0.0, 0.0)
    space.iterations = 20
    space.collision_slop = COLLISION_SLOP
    return space


def cell_size(scenarios: Sequence[Scenario]) -> float:
    """Side of each team's cell [m]: twice the farthest reach of any team, as a power of two.

    A team cannot move farther than its rim speed times its time limit, plus its disturbance
    shifts, from the start; the cell also holds the layout (start, goal, obstacles, random area).
    """
    reach = 0.0
    for sc in scenarios:
        points = [sc.start[:2], sc.goal[:2], *(o[:2] for o in sc.obstacles)]
        if sc.layout is not None:
            x0, y0, x1, y1 = sc.layout.area
            points += [(x0, y0), (x1, y1)]
        extent = max(math.hypot(*p) for p in points) + sc.start_jitter
        shifts = sum(math.hypot(e.dx, e.dy) for e in sc.events if isinstance(e, Disturbance))
        travel = sc.robot.max_speed * sc.time_limit + shifts
        reach = max(reach, extent + travel + 2.0 * sc.team_radius + 1.0)
    return float(2.0 ** math.ceil(math.log2(2.0 * reach)))


class _ConstraintOrder:
    """Keeps every team's constraints in the order its single-team space would hold them.

    Chipmunk solves constraints in the order of one array and removes an element by moving the
    array's last element into its slot. Removing a team's joints would thus move another
    team's joint ahead of its siblings and change that team's Gauss-Seidel order (and its
    trajectory, by up to 1e-4 m over a few steps). So the array always ends with an inert
    placeholder joint (between two bodies outside the space) before anything is removed, and
    placeholders are swept out when they outnumber half the real joints. A mirror of the
    array makes the sweep linear: it removes the first element, which Chipmunk finds at once.
    """

    def __init__(self, space: pymunk.Space) -> None:
        self.space = space
        self.slots: list[pymunk.Constraint] = []
        self.where: dict[pymunk.Constraint, int] = {}
        self._free = (pymunk.Body(1.0, 1.0), pymunk.Body(1.0, 1.0))
        self.placeholders = 0

    def _append(self, constraint: pymunk.Constraint) -> None:
        self.where[constraint] = len(self.slots)
        self.slots.append(constraint)
        self.space.add(constraint)

    def _delete(self, constraint: pymunk.Constraint) -> None:
        i = self.where.pop(constraint)
        last = self.slots.pop()
        if last is not constraint:
            self.slots[i] = last
            self.where[last] = i
        self.space.remove(constraint)

    def _is_placeholder(self, constraint: pymunk.Constraint) -> bool:
        return constraint.a is self._free[0]

    def add(self, constraints: Sequence[pymunk.Constraint]) -> None:
        """Append a team's constraints in the given order."""
        for constraint in constraints:
            self._append(constraint)

    def remove(self, constraints: Sequence[pymunk.Constraint]) -> None:
        """Take constraints out without reordering any other constraint."""
        for constraint in constraints:
            if not self._is_placeholder(self.slots[-1]):
                self._append(pymunk.GearJoint(*self._free, 0.0, 1.0))
                self.placeholders += 1
            self._delete(constraint)
        if self.placeholders > 64 + (len(self.slots) - self.placeholders) // 2:
            self._sweep()

    def _sweep(self) -> None:
        """Rebuild the array without placeholders, every real constraint in its current order."""
        real = [c for c in self.slots if not self._is_placeholder(c)]
        while self.slots:
            self._delete(self.slots[0])
        self.placeholders = 0
        self.add(real)


class Team:
    """The Pymunk objects of one team's episode (rebuilt at every reset)."""

    def __init__(
        self,
        keeper: _ConstraintOrder,
        sc: Scenario,
        start: np.ndarray,
        obstacles: np.ndarray,
        origin: np.ndarray,
    ) -> None:
        space = keeper.space
        team = pymunk.ShapeFilter(group=_TEAM_GROUP)
        ox, oy = float(origin[0]), float(origin[1])
        length, width = sc.payload_extent
        payload = pymunk.Body(
            sc.payload_mass, pymunk.moment_for_box(sc.payload_mass, (length, width))
        )
        payload.angle = float(start[2])
        # Attachment points at the origin (as team 0 has them), then moved into the cell.
        payload.position = (float(start[0]), float(start[1]))
        anchors = [payload.local_to_world(tuple(offset)) for offset in sc.formation_offsets]
        payload.position = (float(start[0]) + ox, float(start[1]) + oy)
        payload_shape = pymunk.Poly.create_box(payload, (length, width))
        payload_shape.filter = team
        payload_shape.friction = 0.5
        space.add(payload, payload_shape)
        self.payload = payload
        self.objects: list = [payload, payload_shape]
        self.robots, self.controls, self.pins, self.parts = [], [], [], []
        load = grip_limit(sc)
        for offset, anchor in zip(sc.formation_offsets, anchors, strict=True):
            position = (anchor[0] + ox, anchor[1] + oy)
            parts = robot_parts(sc, payload, offset, position, float(start[2]), load, team)
            body, shape, pin, control, *traction = parts
            space.add(body, shape, control)
            keeper.add((pin, *traction))
            self.robots.append(body)
            self.controls.append(control)
            self.pins.append(pin)
            self.parts.append(parts)
        self.obstacle_shapes = []
        for x, y, r in obstacles:
            circle = pymunk.Circle(space.static_body, float(r), (float(x) + ox, float(y) + oy))
            circle.friction = 0.5
            space.add(circle)
            self.obstacle_shapes.append(circle)
        self.pending = sorted(sc.events, key=lambda e: e.time)
        self.order = [joint for _, _, pin, _, *traction in self.parts for joint in (pin, *traction)]
        """The team's joints in the order its single-team space holds them."""

    def remove(self, keeper: _ConstraintOrder) -> None:
        """Take every object of this team out of the space."""
        keeper.remove(self.order)
        bodies = [obj for obj in self.objects if obj.space is not None]
        for body, shape, _, control, *_ in self.parts:
            bodies += [obj for obj in (body, shape, control) if obj.space is not None]
        keeper.space.remove(*bodies, *self.obstacle_shapes)

    def detach(self, keeper: _ConstraintOrder, index: int) -> None:
        """Remove robot `index` with its joints, the rest keeping the single-team order."""
        body, shape, pin, control, *traction = self.parts[index]
        order = list(self.order)
        for joint in (pin, *traction):
            i = order.index(joint)
            last = order.pop()
            if last is not joint:
                order[i] = last
        keeper.remove(self.order)
        keeper.space.remove(body, shape, control)
        keeper.add(order)
        self.order = order

    def shapes(self) -> list[pymunk.Shape]:
        """Every shape of the team still in the space."""
        out = [s for s in self.payload.shapes]
        for parts in self.parts:
            if parts[1].space is not None:
                out.append(parts[1])
        return out + self.obstacle_shapes


class BatchWorld:
    """B teams' episodes in a few Pymunk spaces, stepped and measured together.

    Args:
        scenarios: One scenario per team; `SHAPE_FIELDS` must agree across them.
        cell: Side of each team's cell [m]; None derives it (`cell_size`).
        teams_per_space: Teams in each Pymunk space; None fits `ROBOTS_PER_SPACE` robots.
    """

    def __init__(
        self,
        scenarios: Sequence[Scenario],
        cell: float | None = None,
        teams_per_space: int | None = None,
    ) -> None:
        scenarios = list(scenarios)
        if not scenarios:
            raise ValueError("a batch needs at least one team")
        check_team_count(len(scenarios))
        robots = sum(sc.n_robots for sc in scenarios)
        if robots > MAX_BATCH_ROBOTS:
            raise ValueError(f"{len(scenarios)} teams: {robots:,} robots, above the "
                             f"{MAX_BATCH_ROBOTS:,} of one batch (MAX_BATCH_ROBOTS)")  # fmt: skip
        first = scenarios[0]
        for b, sc in enumerate(scenarios):
            for name in SHAPE_FIELDS:
                if getattr(sc, name) != getattr(first, name):
                    raise ValueError(
                        f"team {b}: {name}={getattr(sc, name)!r} differs from team 0's "
                        f"{getattr(first, name)!r}; it must agree across a batch"
                    )
        self.scenarios = scenarios
        self.n_teams = B = len(scenarios)
        self.n_robots = n = first.n_robots
        self.dt = first.dt
        self.substeps = first.substeps
        self._traction = traction_model(first.traction)
        self._by_force = self._traction.acts_on == "robot_force"
        self._team_tyres = np.array([self._traction.constants(sc) for sc in scenarios])
        """(B, C) the tyre model's `constants` of each team's robots."""
        self.cell = float(cell) if cell is not None else cell_size(scenarios)
        columns = math.ceil(math.sqrt(B))
        index = np.arange(B)
        self.origins = self.cell * np.column_stack([index % columns, index // columns]).astype(
            float
        )
        self._shifted = bool(self.origins.any())
        """Whether any team's cell origin is not 0 (a batch of one's is)."""

        if teams_per_space is None:
            teams_per_space = max(1, ROBOTS_PER_SPACE // n)
        self.teams_per_space = per_space = check_teams_per_space(teams_per_space)
        self.spaces = [new_space() for _ in range(math.ceil(B / per_space))]
        """The Pymunk spaces; team b is in `spaces[b // teams_per_space]`."""
        self._keepers = [_ConstraintOrder(space) for space in self.spaces]

        def per_team(values: list[float]) -> np.ndarray:
            return np.asarray(values, dtype=float)

        robots = [sc.robot for sc in scenarios]
        self._limit = per_team([r.max_wheel_speed for r in robots])[:, None, None]
        self._max_change = per_team(
            [r.max_wheel_accel * sc.dt for r, sc in zip(robots, scenarios, strict=True)]
        )[:, None, None]
        self._radius = per_team([r.wheel_radius for r in robots])[:, None]
        self._track = per_team([r.track for r in robots])[:, None]
        self._half_track = self._track / 2
        self.offsets = np.stack([sc.formation_offsets for sc in scenarios])
        halves = [
            np.vstack(
                [np.asarray(sc.payload_extent) / 2.0, np.tile([r.length / 2, r.width / 2], (n, 1))]
            )
            for sc, r in zip(scenarios, robots, strict=True)
        ]
        self._box_halves = np.stack(halves)[:, :, None, :]
        """(B, 1 + I, 1, 2) half sizes of the payload and robot rectangles [m]."""

        self.time = np.zeros(B)
        self.alive = np.ones((B, n), dtype=bool)
        self.attached = np.ones((B, n), dtype=bool)
        self.commands = np.zeros((B, n, 2))
        self._target = np.zeros((B, n, 2))
        self._peak = np.zeros((B, n))
        self._next_event = np.full(B, np.inf)
        self._actuators: list[Actuators | None] = [None] * B
        self._noisy: list[int] = []
        self._wheels = np.zeros((B, n, 2))
        """Realised wheel speeds [rad/s] while some team's actuators are noisy."""
        self._radii = np.repeat(self._radius[:, :, None], n, axis=1) * np.ones((B, n, 2))
        """Wheel radii (B, I, 2) [m]: nominal, or a noisy team's drawn ones."""
        self._teams: list[Team | None] = [None] * B
        self._obstacles: list[np.ndarray] = [np.zeros((0, 3))] * B
        self._dirty = True
        """Whether the accessors must be rebuilt for every team (at first, after a detach)."""
        self._stale: set[int] = set()
        """Teams reset in place since the accessors were last brought up to date."""
        self._speeds_stale = True
        """Whether the commands changed since the nominal (v, omega) were last computed."""

    # Episodes ---------------------------------------------------------------------------------

    def reset_team(
        self,
        b: int,
        start: np.ndarray,
        obstacles: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> None:
        """Start team b's episode afresh: payload at `start` (3,), obstacles (M, 3), at rest.

        `rng` is team b's actuator generator (`mrcap_env.noise.noise_generators`), needed
        when its noise acts on the wheels.
        """
        old = self._teams[b]
        # A team whose robots were all attached keeps its slots: only its rows are re-pointed.
        in_place = old is not None and not self._dirty and bool(self.attached[b].all())
        keeper = self._keeper_of(b)
        if old is not None:
            old.remove(keeper)
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        if self.scenarios[b].checks != "physical":
            self.scenarios[b].check_physical(start, obstacles)
        self._teams[b] = Team(keeper, self.scenarios[b], start, obstacles, self.origins[b])
        self._obstacles[b] = obstacles
        self.time[b] = 0.0
        self.alive[b] = True
        self.attached[b] = True
        self.commands[b] = 0.0
        self._target[b] = 0.0
        self._peak[b] = 0.0
        sc = self.scenarios[b]
        self._actuators[b] = None
        self._radii[b] = sc.robot.wheel_radius
        if sc.noise.actuates:
            if rng is None:
                raise ValueError(f"team {b}: scenario.noise acts on the wheels, so pass rng")
            actuators = Actuators(sc.noise, self.n_robots, sc.robot.wheel_radius, sc.dt, rng)
            self._actuators[b], self._radii[b] = actuators, actuators.radii
        self._noisy = [b for b, a in enumerate(self._actuators) if a is not None]
        self._update_next_event(b)
        self._speeds_stale = True
        if in_place:
            self._stale.add(b)
        else:
            self._dirty = True

    def team_objects(self, b: int) -> Team:
        """Team b's Pymunk objects of its current episode (payload, robots, pins, ...)."""
        return self._teams[b]

    def space_of(self, b: int) -> pymunk.Space:
        """The Pymunk space team b is in."""
        return self.spaces[b // self.teams_per_space]

    def _keeper_of(self, b: int) -> _ConstraintOrder:
        """The constraint order of team b's space."""
        return self._keepers[b // self.teams_per_space]

    def step_physics(self) -> None:
        """One physics step of `dt` in every space (no drive, no events)."""
        for space in self.spaces:
            space.step(self.dt)

    def obstacles(self, b: int) -> np.ndarray:
        """Team b's obstacles (M, 3) x, y, radius [m] in its own frame."""
        return self._obstacles[b]

    @property
    def padded_obstacles(self) -> tuple[np.ndarray, np.ndarray]:
        """Every team's obstacles (B, M, 3) x, y, radius [m] in its own frame, padded with
        zeros to the largest count, and (B, M) True where a row is a real obstacle."""
        self._refresh()
        return self._obstacle_pad, self._obstacle_valid

    def schedule(self, b: int, event: Disturbance | RobotFailure) -> None:
        """Add an event to team b's episode; one due now applies at its next physics step."""
        pending = self._teams[b].pending
        times = [e.time for e in pending]
        pending.insert(bisect.bisect_left(times, event.time), event)
        self._update_next_event(b)

    def _update_next_event(self, b: int) -> None:
        pending = self._teams[b].pending
        self._next_event[b] = pending[0].time if pending else np.inf

    # Accessors of the bodies and pins ---------------------------------------------------------

    def _refresh(self) -> None:
        """Bring the accessors up to date with the resets and removals since the last call."""
        if self._dirty:
            self._index()
        elif self._stale:
            self._reindex(sorted(self._stale))

    def _index(self) -> None:
        """Build the accessors of every team's payload, attached robots and pins."""
        if any(team is None for team in self._teams):
            missing = [b for b, team in enumerate(self._teams) if team is None]
            raise RuntimeError(f"teams {missing} have not been reset")
        live = np.flatnonzero(self.attached.ravel())
        self._live_slots = live
        parts = self._parts(live)
        self._payloads = BodyMemory([team.payload for team in self._teams])
        self._robots = BodyMemory([part[0] for part in parts], writable=self._by_force and "force")
        self._controls = BodyMemory([part[3] for part in parts], writable=True)
        self._pins = PinImpulses([part[2]._constraint for part in parts])
        self._live_teams = live // self.n_robots
        # While no robot is detached, robot slots and live rows coincide.
        self._all_attached = len(live) == self.n_teams * self.n_robots
        self._live_radius = self._radius.ravel()[self._live_teams]
        self._live_track = self._track.ravel()[self._live_teams]
        self._live_half_track = self._half_track.ravel()[self._live_teams]
        self._live_offsets = self.offsets.reshape(-1, 2)[live]
        self._live_tyres = tuple(self._team_tyres[self._live_teams].T)
        self._is_noisy = np.isin(self._live_teams, self._noisy)
        self._update_drive_status()
        self._pad_obstacles()
        self._dirty = False
        self._stale.clear()

    def _reindex(self, teams: list[int]) -> None:
        """Point the accessors' rows of `teams` (reset in place) at their new bodies and pins."""
        rows = np.flatnonzero(np.isin(self._live_teams, teams))
        parts = self._parts(self._live_slots[rows])
        self._payloads.replace(teams, [self._teams[b].payload for b in teams])
        self._robots.replace(rows, [part[0] for part in parts])
        self._controls.replace(rows, [part[3] for part in parts])
        self._pins.replace(rows, [part[2]._constraint for part in parts])
        self._is_noisy = np.isin(self._live_teams, self._noisy)
        self._update_drive_status()
        self._pad_obstacles(teams)
        self._stale.clear()

    def _parts(self, slots: np.ndarray) -> list[tuple]:
        """`robot_parts` of the robots in the given slots (team b's robot i: slot b * I + i)."""
        n = self.n_robots
        return [self._teams[s // n].parts[s % n] for s in slots.tolist()]

    def _pad_obstacles(self, teams: list[int] | None = None) -> None:
        """Every team's obstacles (or those of `teams`) into the padded (B, M, 3) block."""
        full = teams is None
        teams = range(self.n_teams) if full else teams
        m = max(len(self._obstacles[t]) for t in teams)
        if full or m > self._obstacle_pad.shape[1]:
            m = max(len(o) for o in self._obstacles)
            self._obstacle_pad = np.zeros((self.n_teams, m, 3))
            self._obstacle_valid = np.zeros((self.n_teams, m), dtype=bool)
            teams = range(self.n_teams)
        for t in teams:
            o = self._obstacles[t]
            self._obstacle_pad[t] = 0.0
            self._obstacle_pad[t, : len(o)] = o
            self._obstacle_valid[t] = np.arange(self._obstacle_pad.shape[1]) < len(o)
        self._all_obstacles_valid = bool(self._obstacle_valid.all())

    def _update_drive_status(self) -> None:
        self._unpowered = ~self.alive.ravel()[self._live_slots]
        self._any_unpowered = bool(self._unpowered.any())
        self._speeds_stale = True

    # Stepping ---------------------------------------------------------------------------------

    def step(self, wheel_commands: np.ndarray) -> None:
        """Hold wheel commands (B, I, 2) [rad/s] for one control period in every team.

        Commands are clipped to each team's wheel speed limit and rate-limited by its wheel
        acceleration limit at every physics step; a failed robot's commands are zero; events
        apply at the first physics step at or after their time. The joint forces of the state
        that follows are the peaks over the period's physics steps. The commands must be
        finite (the envs validate their actions; this loop does not).
        """
        if np.shape(wheel_commands) != self.commands.shape:
            raise ValueError(
                f"wheel_commands must have shape {self.commands.shape}, "
                f"got {np.shape(wheel_commands)}"
            )
        self._refresh()
        limit = self._limit
        target = np.minimum(np.maximum(wheel_commands, -limit), limit)
        if not self.alive.all():
            target[~self.alive] = 0.0
        self._target = target
        commands, max_change, dt = self.commands, self._max_change, self.dt
        peak = np.zeros(self.n_teams * self.n_robots)
        next_event = self._next_event
        noisy = self._noisy
        for b in noisy:
            self._actuators[b].new_period()
        # When no event can fall due in this period, the per-step check is skipped.
        events_due = bool((next_event - self.time).min() <= self.substeps * dt + 1e-6)
        # Once every command has reached its target, the ramp would add zeros: it is skipped.
        ramping = not (commands == target).all()
        for _ in range(self.substeps):
            if events_due and (next_event <= self.time + 1e-9).any():
                self._apply_events()
                self._refresh()
                ramping = True
            if ramping:
                commands += np.minimum(np.maximum(target - commands, -max_change), max_change)
                ramping = not (commands == target).all()
                self._speeds_stale = True
            for b in noisy:
                self._wheels[b] = self._actuators[b].wheel_speeds(commands[b])
            self._drive()
            for space in self.spaces:
                space.step(dt)
            self.time += dt
            if self._all_attached:
                np.maximum(peak, self._pins.read(), out=peak)
            elif len(self._pins):
                slots = self._live_slots
                peak[slots] = np.maximum(peak[slots], self._pins.read())
        self._peak = peak.reshape(self.n_teams, self.n_robots) / dt

    def _drive(self) -> None:
        """Drive the tyres (the scenario's `TractionModel`) from the robots' headings and
        wheel commands: set every control body's velocity or add every robot's force."""
        if self._speeds_stale:
            self._set_speeds()
        v, omega = self._v, self._omega
        if self._noisy:
            slots, track = self._live_slots, self._live_track
            wheels = self._wheels.reshape(-1, 2)[slots]
            noisy_v, noisy_omega = unicycle(wheels, self._radii.reshape(-1, 2)[slots], track)
            v = np.where(self._is_noisy, noisy_v, v)
            omega = np.where(self._is_noisy, noisy_omega, omega)
        model = self._traction
        if model.reads_twist(self._any_unpowered):
            robot = self._robots.read()
            heading, twist = robot[:, 2], robot[:, 3:]
        else:
            heading, twist = self._robots.read_angle(), None
        out = model.drive(heading, twist, v, omega, self._unpowered, self._live_tyres)
        if self._by_force:
            self._robots.add_force(out)
        else:
            self._controls.write_velocity(out)

    def _set_speeds(self) -> None:
        """Nominal forward speed v [m/s] and yaw rate omega [rad/s] of every attached robot's
        commanded wheels."""
        wheels = self.commands.reshape(-1, 2)
        if not self._all_attached:
            wheels = wheels[self._live_slots]
        r = self._live_radius
        self._v = r * (wheels[:, 0] + wheels[:, 1]) / 2.0
        self._omega = r * (wheels[:, 1] - wheels[:, 0]) / self._live_track
        self._speeds_stale = False

    def _apply_events(self) -> None:
        for b in np.flatnonzero(self._next_event <= self.time + 1e-9):
            team, sc = self._teams[b], self.scenarios[b]
            while team.pending and team.pending[0].time <= self.time[b] + 1e-9:
                event = team.pending.pop(0)
                if isinstance(event, Disturbance):
                    for body in [team.payload, *team.robots, *team.controls]:
                        if body.space is not None:
                            x, y = body.position
                            body.position = (x + event.dx, y + event.dy)
                    self.space_of(int(b)).reindex_shapes_for_body(team.payload)
                    if any(event.impulse):
                        force = (event.impulse[0] / sc.dt, event.impulse[1] / sc.dt)
                        team.payload.apply_force_at_world_point(force, team.payload.position)
                elif isinstance(event, RobotFailure):
                    self.fail_robot(int(b), event.robot, event.mode)
            self._update_next_event(int(b))

    def fail_robot(self, b: int, index: int, mode: str) -> None:
        """Detach and remove robot `index` of team b, or leave it attached and unpowered."""
        if mode not in ("detach", "unpowered"):
            raise ValueError(f"fail_robot mode={mode!r}: must be 'detach' or 'unpowered'")
        if not self.alive[b, index]:
            return
        self.alive[b, index] = False
        self.commands[b, index] = 0.0
        self._target[b, index] = 0.0
        self._speeds_stale = True
        if mode == "detach":
            self.attached[b, index] = False
            self._teams[b].detach(self._keeper_of(b), index)
            self._dirty = True
        elif not self._dirty:
            self._update_drive_status()

    # Measurements -----------------------------------------------------------------------------

    def state(self) -> BatchState:
        """Measure every team (each in its own frame)."""
        self._refresh()
        B, n = self.n_teams, self.n_robots
        p = self._payloads.read()
        r = self._robots.read()
        if self._shifted:
            p[:, :2] -= self.origins
            r[:, :2] -= self.origins[self._live_teams]
        payload_pose, payload_twist = p[:, :3], p[:, 3:6]
        slots = self._live_slots
        cos, sin = np.cos(r[:, 2]), np.sin(r[:, 2])
        vx, vy, omega = r[:, 3], r[:, 4], r[:, 5]
        forward = vx * cos + vy * sin
        turn = omega * self._live_half_track
        radius = self._live_radius
        team_pose = payload_pose[self._live_teams]
        c, s = np.cos(team_pose[:, 2]), np.sin(team_pose[:, 2])
        offsets = self._live_offsets
        ax = team_pose[:, 0] + (offsets[:, 0] * c - offsets[:, 1] * s)
        ay = team_pose[:, 1] + (offsets[:, 0] * s + offsets[:, 1] * c)

        def scatter(values: np.ndarray, fill: float = 0.0) -> np.ndarray:
            if self._all_attached:
                return values.reshape(B, n, *values.shape[1:])
            out = np.full((B * n, *values.shape[1:]), fill)
            out[slots] = values
            return out.reshape(B, n, *values.shape[1:])

        poses = scatter(r[:, :3], np.nan)
        wheels = scatter((forward[:, None] + turn[:, None] * _LEFT_RIGHT) / radius[:, None])
        clearance = self._clearance(payload_pose, poses)
        return BatchState(
            time=self.time.copy(),
            payload_pose=payload_pose,
            payload_twist=payload_twist,
            robot_poses=poses,
            robot_wheels=wheels,
            robot_commands=self.commands.copy(),
            robot_alive=self.alive.copy(),
            lateral_speed=scatter(-vx * sin + vy * cos),
            joint_force=self._peak.copy(),
            joint_error=scatter(np.sqrt((ax - r[:, 0]) ** 2 + (ay - r[:, 1]) ** 2)),
            clearance=clearance,
            contact=clearance <= CONTACT_DISTANCE,
        )

    def _clearance(self, payload_pose: np.ndarray, robot_poses: np.ndarray) -> np.ndarray:
        """(B,) smallest distance from any attached body rectangle to any obstacle [m]."""
        obstacles = self._obstacle_pad
        if obstacles.shape[1] == 0:
            return np.full(self.n_teams, np.inf)
        poses = np.concatenate([payload_pose[:, None, :], robot_poses], axis=1)
        dx = obstacles[:, None, :, 0] - poses[:, :, 0, None]
        dy = obstacles[:, None, :, 1] - poses[:, :, 1, None]
        c, s = np.cos(poses[:, :, 2, None]), np.sin(poses[:, :, 2, None])
        half_x, half_y = self._box_halves[..., 0], self._box_halves[..., 1]
        out_x = np.maximum(np.abs(c * dx + s * dy) - half_x, 0.0)
        out_y = np.maximum(np.abs(-s * dx + c * dy) - half_y, 0.0)
        gap = np.sqrt(out_x * out_x + out_y * out_y) - obstacles[:, None, :, 2]
        if self._all_attached and self._all_obstacles_valid:
            nearest = gap.min(axis=(1, 2))
            if not np.isnan(nearest).any():
                return nearest
        valid = self._obstacle_valid[:, None, :] & ~np.isnan(gap)
        return np.where(valid, gap, np.inf).min(axis=(1, 2))

    def __getstate__(self) -> dict:
        raise TypeError(
            "a BatchWorld cannot be pickled or copied: its accessors point into this process's "
            "memory; build a new one from its scenarios instead"
        )

    _ACCESSORS = ("_payloads", "_robots", "_controls", "_pins")

    def portable_state(self) -> dict:
        """Everything but the accessors (C memory), for `from_portable_state` in another
        process: what a one-team `World` pickles. The solver's warm start is not kept."""
        state = self.__dict__.copy()
        for key in self._ACCESSORS:
            state.pop(key, None)
        return state

    @classmethod
    def from_portable_state(cls, state: dict) -> BatchWorld:
        """The world `portable_state` describes, its accessors rebuilt at the next step."""
        world = cls.__new__(cls)
        world.__dict__.update(state)
        world._dirty = True
        world._stale = set()
        for keeper in world._keepers:  # Chipmunk's constraint array in the mirror's order
            keeper.space.remove(*keeper.slots)
            keeper.space.add(*keeper.slots)
        return world

    # Diagnostics ------------------------------------------------------------------------------

    def cross_team_pairs(self, margin: float = 1.0) -> int:
        """Shapes of other teams inside any team's bounding box grown by `margin` [m].

        Zero means the broad phase cannot pair shapes of two teams.
        """
        owner = {}
        for b, team in enumerate(self._teams):
            for shape in team.shapes():
                owner[id(shape)] = b
        count = 0
        for b, team in enumerate(self._teams):
            boxes = [shape.bb for shape in team.shapes()]
            bb = pymunk.BB(
                min(x.left for x in boxes) - margin,
                min(x.bottom for x in boxes) - margin,
                max(x.right for x in boxes) + margin,
                max(x.top for x in boxes) + margin,
            )
            hits = self.space_of(b).bb_query(bb, pymunk.ShapeFilter())
            count += sum(owner.get(id(shape), b) != b for shape in hits)
        return count
