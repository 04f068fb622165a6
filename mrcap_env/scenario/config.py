"""Scenario configuration: frozen, keyword-only dataclasses validated on construction.

Every length is in m, mass in kg, time in s, angle in rad, force in N.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario import formations
from mrcap_env.world.traction import MODELS

FormationSpec = str | tuple[tuple[float, float], ...]
TRACTIONS = tuple(MODELS)
"""`Scenario.traction`: how the tyres hold the ground (`mrcap_env.world.traction`).

`coulomb` (the default, every published number) sticks until the grip limit, like static
friction: a formation a few micrometres off its rigid geometry can then stay locked in stress
at that limit (docs/learned.md). `slip` pushes each wheel with a force proportional to its
slip speed, up to the same limit, so such stress relaxes once the commands agree."""
CHECKS = ("physical", "kinematic")
"""`Scenario.checks`: the physics world's consistency checks, or only the kinematic world's.

`kinematic` skips what only bodies need (robot footprints apart, the team clear of every
obstacle at start and goal), so the layouts the paper's pure simulation runs are accepted;
a physics world then refuses such a scenario with the check's own message."""

MAX_ROBOTS = 1024
"""Largest team [robots]: the world, the planner and the metrics stay within seconds and a few
hundred MiB per step up to here (docs/robustness.md)."""
MAX_COORDINATE_M = 100.0
"""Largest |x| or |y| of a start, goal, obstacle or layout area, and largest size of a robot,
formation or payload [m]: the expert's corridor grid (0.1 m cells over the world's extent) grows
with the square of the extent, to about 4 million cells (100 MiB) here."""
MAX_HEADING_RAD = 64.0 * math.pi
"""Largest |heading| of a start or goal [rad] (32 turns): beyond it a float heading has lost
the precision that the planner's angle differences need, so it cannot mean what it says."""
MAX_IMPULSE_NS = 1e4
"""Largest disturbance impulse on the payload [N s]: it is spread over one physics step, and
beyond this the joints and the solver blow up rather than model a push."""
MAX_ENV_STEPS = 10_000_000
"""Largest episode length `time_limit / control_period` [env steps]."""
MAX_SUBSTEPS = 10_000
"""Largest number of physics steps per env step (`control_period / dt`)."""
MAX_OBSTACLES = 10_000
"""Most obstacles of a scenario or a random layout: the physics world, the observation's
nearest-obstacle search and the expert's corridor grid stay within seconds per episode."""
MAX_EVENTS = 1_000
"""Most events (disturbances and failures) of a scenario: each is checked at every env step."""
MIN_SIZE_M = 1e-3
"""Smallest robot dimension (wheel radius, track, length, width), payload side and obstacle
radius [m]: a body far smaller has a moment of inertia that rounds to zero, which Pymunk
refuses, and a 1e-300 m size divides by zero."""
MIN_MASS_KG = 1e-3
"""Smallest robot or payload mass [kg], for the same reason."""
MAX_GOAL_TOLERANCE_M = 1.0
"""Largest `goal_tolerance` [m]: a wider one reports success far from the goal (the presets
use 0.02 m; the team itself is about 1.8 m across)."""


class UnknownFieldError(UsageError, TypeError):
    """An unknown keyword argument: a `TypeError` worded as Python's own, and a `UsageError`."""


def _check(condition: bool, owner: str, name: str, value: Any, rule: str) -> None:
    if not condition:
        raise ValueError(f"{owner}.{name}={value!r}: {rule}")


def _finite(values: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_sequence(value: Any) -> bool:
    return isinstance(value, list | tuple | np.ndarray)


def _conforms(value: Any, hint: Any) -> bool:
    """True if `value` is of the type annotation `hint` (numbers for floats, sequences for
    tuples, any mapping for dicts); the dataclasses' own checks then test the ranges."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_conforms(value, a) for a in args)
    if hint is type(None):
        return value is None
    if origin is Literal:
        return isinstance(value, str) and value in args
    if origin is tuple:
        if not _is_sequence(value):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_conforms(v, args[0]) for v in value)
        return len(value) == len(args) and all(map(_conforms, value, args))
    if origin is dict or hint is dict:
        return isinstance(value, Mapping)
    if hint is float:
        return _is_real(value)
    if hint is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if hint is Any:
        return True
    return isinstance(value, hint)


_HINTS: dict[type, dict[str, Any]] = {}


def _check_types(obj: Any, owner: str, skip: tuple[str, ...] = ()) -> None:
    """Raise ValueError naming the first field of the dataclass `obj` not of its declared
    type (`scenario.start=None: expected (float, float, float)`), before any check uses it."""
    cls = type(obj)
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    for name, hint in _HINTS[cls].items():
        if name in skip:
            continue
        value = getattr(obj, name)
        if not _conforms(value, hint):
            text = repr(value)
            text = text if len(text) <= 60 else text[:57] + "..."
            also = " (or a mapping of its fields)" if dataclasses.is_dataclass(hint) else ""
            raise ValueError(f"{owner}.{name}={text}: expected {_describe(hint)}{also}")


def _describe(hint: Any) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    if hint is type(None):
        return "None"
    if origin is Literal:
        return "one of " + ", ".join(map(repr, args))
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_describe(args[0])}"
        return f"({', '.join(_describe(a) for a in args)})"
    if origin is dict or hint is dict:
        return "a mapping"
    if hint in (float, int, str):
        return {"float": "a number", "int": "an integer", "str": "text"}[hint.__name__]
    return f"a {getattr(hint, '__name__', hint)}"


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """A differential-drive robot, TurtleBot3 Waffle Pi-like by default."""

    wheel_radius: float = 0.033
    """Wheel radius [m]."""
    track: float = 0.287
    """Distance between the two wheels [m]."""
    length: float = 0.281
    """Footprint along the heading [m]."""
    width: float = 0.306
    """Footprint across the heading [m]."""
    mass: float = 1.8
    """Mass [kg]."""
    max_wheel_speed: float = 0.26 / 0.033
    """Wheel angular speed limit [rad/s] (0.26 m/s at the rim)."""
    max_wheel_accel: float = 20.0
    """Wheel angular acceleration limit [rad/s^2]."""

    def __post_init__(self) -> None:
        _check_types(self, "robot")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            _check(
                math.isfinite(value) and value > 0, "robot", f.name, value, "must be finite and > 0"
            )
        for name in ("wheel_radius", "track", "length", "width"):
            value = getattr(self, name)
            _check(MIN_SIZE_M <= value <= MAX_COORDINATE_M, "robot", name, value,
                   f"must be in [{MIN_SIZE_M:g}, {MAX_COORDINATE_M:g}] m "
                   "(MIN_SIZE_M, MAX_COORDINATE_M)")  # fmt: skip
        _check(self.mass >= MIN_MASS_KG, "robot", "mass", self.mass,
               f"must be >= {MIN_MASS_KG:g} kg (MIN_MASS_KG)")  # fmt: skip

    @property
    def max_speed(self) -> float:
        """Linear speed limit of a wheel rim [m/s]."""
        return self.max_wheel_speed * self.wheel_radius

    @property
    def radius(self) -> float:
        """Radius of the circle swept by the footprint when pivoting [m]."""
        return 0.5 * math.hypot(self.length, self.width)


@dataclass(frozen=True, kw_only=True)
class Disturbance:
    """A shift of the whole team by (dx, dy) and/or an impulse on the payload at `time`."""

    time: float
    """Sim time of the event [s]."""
    dx: float = 0.0
    """World-frame shift along x [m]."""
    dy: float = 0.0
    """World-frame shift along y [m]."""
    impulse: tuple[float, float] = (0.0, 0.0)
    """World-frame impulse on the payload centroid [N s], spread over one physics step."""

    def __post_init__(self) -> None:
        _check_types(self, "disturbance")
        _check(
            self.time >= 0 and math.isfinite(self.time), "disturbance", "time", self.time, ">= 0"
        )
        _check(
            _finite([self.dx, self.dy, *self.impulse]),
            "disturbance",
            "dx/dy/impulse",
            (self.dx, self.dy, self.impulse),
            "must be finite",
        )
        _check(
            max(abs(self.dx), abs(self.dy)) <= MAX_COORDINATE_M,
            "disturbance",
            "dx/dy",
            (self.dx, self.dy),
            f"a shift must be within +-{MAX_COORDINATE_M:g} m (MAX_COORDINATE_M)",
        )
        _check(
            float(np.hypot(*self.impulse)) <= MAX_IMPULSE_NS,
            "disturbance",
            "impulse",
            self.impulse,
            f"must be at most {MAX_IMPULSE_NS:g} N s (MAX_IMPULSE_NS)",
        )


@dataclass(frozen=True, kw_only=True)
class RobotFailure:
    """Robot `robot` fails at `time`: detached and removed, or left attached but unpowered."""

    time: float
    """Sim time of the event [s]."""
    robot: int
    """Index of the failing robot."""
    mode: Literal["detach", "unpowered"] = "detach"
    """`detach` removes the robot; `unpowered` leaves it attached with free-rolling wheels."""

    def __post_init__(self) -> None:
        _check_types(self, "failure")
        _check(self.time >= 0 and math.isfinite(self.time), "failure", "time", self.time, ">= 0")
        _check(self.robot >= 0, "failure", "robot", self.robot, ">= 0")
        _check(
            self.mode in ("detach", "unpowered"),
            "failure",
            "mode",
            self.mode,
            "one of 'detach', 'unpowered'",
        )


@dataclass(frozen=True, kw_only=True)
class RandomLayout:
    """Seeded generator of starts, goals and obstacle fields (used when a scenario has one)."""

    area: tuple[float, float, float, float] = (-1.0, -4.0, 12.0, 4.0)
    """Region (x_min, y_min, x_max, y_max) that holds start, goal and obstacles [m]."""
    min_distance: float = 6.0
    """Smallest start-to-goal distance [m]."""
    n_obstacles: tuple[int, int] = (2, 6)
    """Inclusive range of the number of obstacles."""
    obstacle_radius: tuple[float, float] = (0.05, 0.25)
    """Range of obstacle radii [m]."""
    spread: float = 1.0
    """Standard deviation of each obstacle's offset from the start-goal line [m]."""
    corridor_radius: float | None = None
    """Radius of the disc that must find a corridor from start to goal [m]; None: the team's
    radius. Smaller keeps layouts whose gaps only a turned team passes."""

    def __post_init__(self) -> None:
        _check_types(self, "layout")
        x0, y0, x1, y1 = self.area
        _check(
            x1 > x0 and y1 > y0, "layout", "area", self.area, "needs x_max > x_min, y_max > y_min"
        )
        _check(
            _finite(self.area) and max(map(abs, self.area)) <= MAX_COORDINATE_M,
            "layout",
            "area",
            self.area,
            f"must lie within +-{MAX_COORDINATE_M:g} m (MAX_COORDINATE_M)",
        )
        _check(self.min_distance > 0, "layout", "min_distance", self.min_distance, "> 0")
        lo, hi = self.n_obstacles
        _check(0 <= lo <= hi, "layout", "n_obstacles", self.n_obstacles, "needs 0 <= low <= high")
        _check(hi <= MAX_OBSTACLES, "layout", "n_obstacles", self.n_obstacles,
               f"must be <= {MAX_OBSTACLES:,} (MAX_OBSTACLES)")  # fmt: skip
        rlo, rhi = self.obstacle_radius
        _check(
            _finite(self.obstacle_radius) and MIN_SIZE_M <= rlo <= rhi <= MAX_COORDINATE_M,
            "layout",
            "obstacle_radius",
            self.obstacle_radius,
            f"needs {MIN_SIZE_M:g} m <= low <= high <= {MAX_COORDINATE_M:g} m",
        )
        _check(
            _finite((self.min_distance,)) and self.min_distance <= 4 * MAX_COORDINATE_M,
            "layout",
            "min_distance",
            self.min_distance,
            "must be finite and fit in the area",
        )
        _check(_finite((self.spread,)) and self.spread > 0, "layout", "spread", self.spread, "> 0")
        radius = self.corridor_radius
        _check(
            radius is None or (_finite((radius,)) and radius > 0),
            "layout",
            "corridor_radius",
            radius,
            "> 0 or None",
        )


@dataclass(frozen=True, kw_only=True)
class Noise:
    """Sensor and actuator imperfections; all zero (the default) is the ideal world.

    Measurement noise is what the observation (and so every policy) sees; the metrics use the
    true state. All randomness comes from the episode's seeded generator.
    """

    position_std: float = 0.0
    """Std of each measured x and y (payload, robots), drawn per observation [m]."""
    heading_std: float = 0.0
    """Std of each measured heading, drawn per observation [rad]."""
    position_bias: tuple[float, float] = (0.0, 0.0)
    """Constant offset of every measured position (x, y) [m]."""
    heading_bias: float = 0.0
    """Constant offset of every measured heading [rad]."""
    drift_std: float = 0.0
    """Odometry drift: random walk of the positions' common offset, std per axis [m/sqrt(s)]."""
    delay: float = 0.0
    """Age of the measurement the observation shows [s] (whole control periods)."""
    wheel_speed_std: float = 0.0
    """Std of each wheel's speed error, drawn per control period [rad/s]."""
    motor_lag: float = 0.0
    """Time constant of the first-order lag from commanded to realised wheel speed [s]."""
    wheel_radius_std: float = 0.0
    """Std of each wheel's true radius about the nominal one, drawn per episode [m]."""

    def __post_init__(self) -> None:
        _check_types(self, "noise")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("_bias"):
                _check(_finite(value), "noise", f.name, value, "must be finite")
                continue
            _check(
                math.isfinite(value) and value >= 0, "noise", f.name, value, "must be finite, >= 0"
            )
        _check(len(self.position_bias) == 2, "noise", "position_bias", self.position_bias, "(x, y)")

    @property
    def measures(self) -> bool:
        """True if the observation differs from the true state."""
        return any(
            (self.position_std, self.heading_std, *self.position_bias, self.heading_bias,
             self.drift_std, self.delay)
        )  # fmt: skip

    @property
    def actuates(self) -> bool:
        """True if the realised wheel speeds differ from the commanded ones."""
        return any((self.wheel_speed_std, self.motor_lag, self.wheel_radius_std))

    @property
    def active(self) -> bool:
        """True if any imperfection is on."""
        return self.measures or self.actuates


NOISE_PRESETS: dict[str, Noise] = {
    "none": Noise(),
    "vicon": Noise(
        position_std=0.001,
        heading_std=0.002,
        wheel_speed_std=0.05,
        motor_lag=0.05,
        wheel_radius_std=0.0002,
    ),
    "gazebo": Noise(
        position_std=0.002,
        heading_std=0.005,
        drift_std=0.002,
        delay=0.1,
        wheel_speed_std=0.1,
        motor_lag=0.05,
        wheel_radius_std=0.0003,
    ),
}
"""Named noise settings (docs/env.md, "Noise"): the paper's hardware trials under Vicon (1 mm)
and its Gazebo trial with drifting odometry, each with TurtleBot3-like actuators."""


def resolve_noise(value: Noise | str | dict[str, Any]) -> Noise:
    """A `Noise` from itself, a `NOISE_PRESETS` name, or a mapping of its fields."""
    if isinstance(value, Noise):
        return value
    if isinstance(value, str):
        if value not in NOISE_PRESETS:
            hint = did_you_mean(value, sorted(NOISE_PRESETS), list_known=True)
            raise UsageError(f"unknown noise preset {value!r}{hint}")
        return NOISE_PRESETS[value]
    if isinstance(value, dict):
        names = [f.name for f in dataclasses.fields(Noise)]
        for key in value:
            if key not in names:
                raise UsageError(f"unknown noise field {key!r}{did_you_mean(key, names)}")
        fields = dict(value)
        if "position_bias" in fields:
            fields["position_bias"] = tuple(float(v) for v in fields["position_bias"])
        return Noise(**fields)
    raise ValueError(f"scenario.noise={value!r}: must be a Noise, a preset name or a mapping")


@dataclass(frozen=True, kw_only=True)
class RewardWeights:
    """Weights of the named reward terms (each term is also reported unweighted)."""

    progress: float = 10.0
    """Per metre of progress of the payload toward the goal [1/m]."""
    collision: float = -1.0
    """Per env step with any obstacle contact."""
    joint_stress: float = -0.001
    """Per N of the largest payload-joint force, per env step [1/N]."""
    effort: float = -0.001
    """Per (normalised wheel command)^2 summed over wheels, per env step."""
    success: float = 10.0
    """Once, when the goal is reached."""
    geodesic: float = 0.0
    """Per metre of decrease of the geodesic distance to the goal, the way around the obstacles
    for the team's disc (`mrcap_env.scenario.geodesic`) [1/m]: potential-based shaping that
    does not punish a detour around a pole; 0 (the default) skips the distance field."""

    def __post_init__(self) -> None:
        _check_types(self, "reward")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            _check(math.isfinite(value), "reward", f.name, value, "must be finite")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One transport task: team, payload, start, goal, obstacles, events and limits."""

    name: str = "custom"
    """Preset or user name."""
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Payload centroid start pose (x [m], y [m], heading [rad])."""
    goal: tuple[float, float, float] = (5.0, 0.0, 0.0)
    """Payload centroid goal pose (x [m], y [m], heading [rad]); the heading is not required."""
    obstacles: tuple[tuple[float, float, float], ...] = ()
    """Static circular obstacles (x [m], y [m], radius [m])."""
    n_robots: int = 4
    """Number of robots I."""
    formation: FormationSpec = "square"
    """A formation name (`formations.NAMES`) or explicit (R_i [m], psi_i [rad])."""
    robot: RobotSpec = field(default_factory=RobotSpec)
    """Robot model."""
    payload_size: tuple[float, float] | None = None
    """Payload rectangle (length along its x, width) [m]; None covers the formation."""
    payload_mass: float = 2.0
    """Payload mass [kg]."""
    friction: float = 0.8
    """Tyre-ground friction coefficient; sets each robot's traction force and torque."""
    traction: str = "coulomb"
    """Tyre model (`TRACTIONS`): stick until the grip limit, or force proportional to slip."""
    slip_damping: float = 300.0
    """Ground force per wheel per m/s of wheel slip under `traction="slip"` [N s/m]."""
    joint_max_force: float = 1000.0
    """Strength of each payload pivot joint [N]."""
    dt: float = 0.02
    """Physics step [s]."""
    control_period: float = 0.1
    """Env step: the time one action is held [s]; a whole multiple of `dt`."""
    time_limit: float = 900.0
    """Episode truncation time [s] (the paper's staged motion takes up to 4 Ts per plan step)."""
    goal_tolerance: float = 0.02
    """Success radius around the goal position [m]."""
    settle_speed: float = 0.02
    """Payload speed below which it counts as at rest [m/s]."""
    start_jitter: float = 0.0
    """Uniform random offset of the start position in each axis, drawn at reset [m]."""
    system_radius: float | None = None
    """Radius the planner keeps from obstacle edges [m]; None derives it from the geometry."""
    n_obstacle_obs: int = 8
    """Number of nearest obstacles in the observation."""
    events: tuple[Disturbance | RobotFailure, ...] = ()
    """Injected events, by sim time."""
    layout: RandomLayout | None = None
    """If set, start, goal and obstacles are drawn from it at every reset."""
    reward: RewardWeights = field(default_factory=RewardWeights)
    """Reward weights."""
    planner: dict[str, Any] = field(default_factory=dict)
    """Planner parameter overrides (validated by the planner)."""
    noise: Noise = field(default_factory=Noise)
    """Sensor and actuator noise (a `Noise`; `with_overrides` also takes a preset name)."""
    checks: Literal["physical", "kinematic"] = "physical"
    """Consistency checks: `physical` (no robots or team overlapping obstacles) or `kinematic`."""

    def __post_init__(self) -> None:
        own = "scenario"
        for name, limit in (("obstacles", MAX_OBSTACLES), ("events", MAX_EVENTS),
                            ("formation", MAX_ROBOTS)):  # fmt: skip
            value = getattr(self, name)  # counted first: each is checked one by one below
            if _is_sequence(value) and len(value) > limit:
                raise ValueError(
                    f"{own}.{name}: {len(value):,} entries; at most {limit:,} "
                    f"(MAX_{'ROBOTS' if name == 'formation' else name.upper()})"
                )
        _check_types(self, own)
        _check(
            isinstance(self.n_robots, int | np.integer)
            and not isinstance(self.n_robots, bool)
            and self.n_robots >= 1,
            own,
            "n_robots",
            self.n_robots,
            "must be an integer >= 1",
        )
        _check(
            self.n_robots <= MAX_ROBOTS,
            own,
            "n_robots",
            self.n_robots,
            f"must be <= {MAX_ROBOTS} (MAX_ROBOTS)",
        )
        for name in ("start", "goal"):
            value = getattr(self, name)
            _check(
                len(value) == 3 and _finite(value),
                own,
                name,
                value,
                "must be 3 finite numbers (x, y, heading)",
            )
            _check(
                max(abs(value[0]), abs(value[1])) <= MAX_COORDINATE_M,
                own,
                name,
                value,
                f"x and y must be within +-{MAX_COORDINATE_M:g} m (MAX_COORDINATE_M)",
            )
            _check(
                abs(value[2]) <= MAX_HEADING_RAD,
                own,
                name,
                value,
                f"the heading must be within +-{MAX_HEADING_RAD:.0f} rad (MAX_HEADING_RAD)",
            )
        for name in (
            "payload_mass",
            "friction",
            "slip_damping",
            "joint_max_force",
            "dt",
            "control_period",
            "time_limit",
            "goal_tolerance",
            "settle_speed",
        ):
            value = getattr(self, name)
            _check(math.isfinite(value) and value > 0, own, name, value, "must be finite and > 0")
        _check(self.payload_mass >= MIN_MASS_KG, own, "payload_mass", self.payload_mass,
               f"must be >= {MIN_MASS_KG:g} kg (MIN_MASS_KG)")  # fmt: skip
        self._check_goal_tolerance()
        _check(
            0 <= self.start_jitter <= MAX_COORDINATE_M,
            own,
            "start_jitter",
            self.start_jitter,
            f"must be in [0, {MAX_COORDINATE_M:g}] m",
        )
        ratio = self.control_period / self.dt
        _check(
            ratio <= MAX_SUBSTEPS + 0.5,
            own,
            "dt",
            self.dt,
            f"control_period / dt must be <= {MAX_SUBSTEPS} physics steps (MAX_SUBSTEPS)",
        )
        _check(
            self.time_limit / self.control_period <= MAX_ENV_STEPS,
            own,
            "time_limit",
            self.time_limit,
            f"time_limit / control_period must be <= {MAX_ENV_STEPS:,} env steps (MAX_ENV_STEPS)",
        )
        _check(
            abs(ratio - round(ratio)) < 1e-9,
            own,
            "control_period",
            self.control_period,
            f"must be a whole multiple of dt={self.dt}",
        )
        _check(
            0 <= self.n_obstacle_obs <= 4096,
            own,
            "n_obstacle_obs",
            self.n_obstacle_obs,
            "must be in [0, 4096]",
        )
        if self.payload_size is not None:
            _check(
                len(self.payload_size) == 2
                and _finite(self.payload_size)
                and MIN_SIZE_M <= min(self.payload_size)
                and max(self.payload_size) <= 2 * MAX_COORDINATE_M,
                own,
                "payload_size",
                self.payload_size,
                f"must be two finite sizes in [{MIN_SIZE_M:g}, {2 * MAX_COORDINATE_M:g}] m",
            )
        if self.system_radius is not None:
            _check(
                math.isfinite(self.system_radius) and 0 < self.system_radius <= MAX_COORDINATE_M,
                own,
                "system_radius",
                self.system_radius,
                f"must be in (0, {MAX_COORDINATE_M:g}] m",
            )
        for i, obstacle in enumerate(self.obstacles):
            _check(
                len(obstacle) == 3
                and _finite(obstacle)
                and obstacle[2] >= MIN_SIZE_M
                and max(abs(obstacle[0]), abs(obstacle[1]), obstacle[2]) <= MAX_COORDINATE_M,
                own,
                f"obstacles[{i}]",
                obstacle,
                f"must be (x, y, radius >= {MIN_SIZE_M:g}), each within {MAX_COORDINATE_M:g} m",
            )
        _check(isinstance(self.noise, Noise), own, "noise", self.noise, "must be a Noise")
        _check(
            isinstance(self.reward, RewardWeights),
            own,
            "reward",
            self.reward,
            "must be a RewardWeights (or a mapping of its fields)",
        )
        steps = self.noise.delay / self.control_period
        _check(
            abs(steps - round(steps)) < 1e-9,
            "noise",
            "delay",
            self.noise.delay,
            f"must be a whole multiple of control_period={self.control_period}",
        )
        _check(self.checks in CHECKS, own, "checks", self.checks, f"must be one of {CHECKS}")
        _check(
            self.traction in TRACTIONS, own, "traction", self.traction,
            f"must be one of {TRACTIONS}",
        )  # fmt: skip
        offsets = formations.resolve(self.formation, self.n_robots, self.robot.radius)
        polar = np.asarray(offsets, dtype=float).reshape(-1, 2)
        reach = float(np.max(np.abs(polar[:, 0]), initial=0.0))
        _check(
            bool(np.all(np.abs(polar[:, 1]) <= MAX_HEADING_RAD)),
            own,
            "formation",
            "psi_i",
            f"each angle must be within +-{MAX_HEADING_RAD:.0f} rad (MAX_HEADING_RAD)",
        )
        _check(
            reach <= MAX_COORDINATE_M,
            own,
            "formation",
            f"radius {reach:.3g} m",
            f"a robot's distance from the centroid must be <= {MAX_COORDINATE_M:g} m",
        )
        if self.checks == "physical":
            formations.check_no_overlap(offsets, self.robot.radius)
        failed: set[int] = set()
        for event in self.events:
            if isinstance(event, RobotFailure):
                _check(
                    event.robot < self.n_robots,
                    own,
                    "events",
                    event,
                    f"robot index must be < n_robots={self.n_robots}",
                )
                _check(
                    event.robot not in failed,
                    own,
                    "events",
                    event,
                    f"robot {event.robot} already fails in an earlier event; a robot fails once",
                )
                failed.add(event.robot)
        if self.layout is not None:
            self._check_layout_area()
        if self.layout is None and self.checks == "physical":
            self.check_layout(
                np.asarray(self.start),
                np.asarray(self.goal),
                np.asarray(self.obstacles, dtype=float).reshape(-1, 3),
            )

    def _check_goal_tolerance(self) -> None:
        tolerance = self.goal_tolerance
        _check(tolerance <= MAX_GOAL_TOLERANCE_M, "scenario", "goal_tolerance", tolerance,
               f"must be <= {MAX_GOAL_TOLERANCE_M:g} m (MAX_GOAL_TOLERANCE_M: a wider one "
               "reports success away from the goal)")  # fmt: skip

    def _check_layout_area(self) -> None:
        """A random layout's area must hold the team at a start and a goal `min_distance`
        apart: otherwise no draw can succeed (`presets.sample_layout`)."""
        x0, y0, x1, y1 = self.layout.area
        margin = self.team_radius
        width, height = x1 - x0 - 2 * margin, y1 - y0 - 2 * margin
        _check(
            width > 0 and height > 0 and math.hypot(width, height) >= self.layout.min_distance,
            "layout",
            "area",
            self.layout.area,
            f"cannot hold a start and a goal {self.layout.min_distance:g} m apart with the "
            f"team's radius {margin:.3g} m kept from its edges; widen it or lower min_distance",
        )

    # Derived geometry -------------------------------------------------------------------------

    @property
    def formation_offsets(self) -> np.ndarray:
        """Robot attachment points in the payload frame, (I, 2) [m]."""
        return formations.offsets(
            formations.resolve(self.formation, self.n_robots, self.robot.radius)
        )

    @property
    def payload_extent(self) -> tuple[float, float]:
        """Payload rectangle (length, width) [m]."""
        if self.payload_size is not None:
            return (float(self.payload_size[0]), float(self.payload_size[1]))
        xy = self.formation_offsets
        margin = 2.0 * self.robot.radius
        return (float(np.ptp(xy[:, 0]) + margin), float(np.ptp(xy[:, 1]) + margin))

    @property
    def team_radius(self) -> float:
        """Radius of the smallest centroid-centred disc holding payload and robots [m]."""
        half = 0.5 * np.asarray(self.payload_extent)
        reach = np.linalg.norm(self.formation_offsets, axis=1).max() + self.robot.radius
        return float(max(np.hypot(*half), reach))

    @property
    def planner_system_radius(self) -> float:
        """Clearance the planner aims for between the centroid and an obstacle edge [m]."""
        if self.system_radius is not None:
            return self.system_radius
        return self.team_radius + 0.1

    @property
    def twist_limits(self) -> np.ndarray:
        """Payload twist that a normalised twist action of 1 means: vx, vy [m/s], yaw [rad/s]."""
        speed = self.robot.max_speed
        arm = float(np.linalg.norm(self.formation_offsets, axis=1).max())
        return np.array([speed, speed, speed / max(arm, self.robot.track / 2.0)])

    @property
    def substeps(self) -> int:
        """Physics steps per env step."""
        return round(self.control_period / self.dt)

    def check_physical(self, start: np.ndarray, obstacles: np.ndarray) -> None:
        """Raise ValueError if robots overlap each other or the team at `start` overlaps an
        obstacle: what a physics world needs and a `checks="kinematic"` scenario skipped."""
        offsets = formations.resolve(self.formation, self.n_robots, self.robot.radius)
        formations.check_no_overlap(offsets, self.robot.radius)
        goal = np.asarray(self.goal, dtype=float)
        if self.layout is not None:
            goal = np.array([np.inf, np.inf, 0.0])  # a drawn goal was checked when drawn
        self.check_layout(np.asarray(start, dtype=float), goal, obstacles)

    def check_layout(self, start: np.ndarray, goal: np.ndarray, obstacles: np.ndarray) -> None:
        """Raise ValueError if the start or goal footprint overlaps an obstacle."""
        for name, pose in (("start", start), ("goal", goal)):
            for obstacle in obstacles:
                gap = np.hypot(*(pose[:2] - obstacle[:2])) - obstacle[2] - self.team_radius
                _check(
                    gap > 0,
                    "scenario",
                    name,
                    tuple(np.round(pose, 3).tolist()),
                    f"team (radius {self.team_radius:.2f} m) overlaps obstacle "
                    f"{tuple(np.round(obstacle, 3).tolist())}",
                )


def _reward_with(base: RewardWeights, changes: Mapping[str, Any]) -> RewardWeights:
    """`base` with the weights named in `changes` replaced (`reward={"joint_stress": -0.01}`)."""
    names = [f.name for f in dataclasses.fields(RewardWeights)]
    for key in changes:
        if key not in names:
            raise UsageError(f"unknown reward term {key!r}{did_you_mean(key, names)}")
    return dataclasses.replace(base, **{k: float(v) for k, v in changes.items()})


def _replace_fields(base: Any, changes: Mapping[str, Any], owner: str) -> Any:
    """The dataclass `base` with the fields of `changes` replaced (lists as tuples); an
    unknown name raises `UnknownFieldError` with the closest field."""
    names = [f.name for f in dataclasses.fields(base)]
    for key in changes:
        if key not in names:
            raise UnknownFieldError(f"unknown {owner} field {key!r}{did_you_mean(key, names)}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in changes.items()}
    return dataclasses.replace(base, **values)


def _floats(value: Any) -> Any:
    """A sequence of numbers as a tuple of floats; anything else as it is, for the field's
    own check to name."""
    if _is_sequence(value) and all(_is_real(v) for v in value):
        return tuple(float(v) for v in value)
    return value


def _event(value: Any) -> Any:
    """An event, or a mapping of a `RobotFailure`'s fields (it names a `robot`) or a
    `Disturbance`'s."""
    if not isinstance(value, Mapping):
        return value
    if "robot" in value:
        return _replace_fields(RobotFailure(time=0.0, robot=0), value, "failure")
    return _replace_fields(Disturbance(time=0.0), value, "disturbance")


def with_overrides(base: Scenario, **overrides: Any) -> Scenario:
    """Return `base` with fields replaced; unknown names raise with the closest suggestion."""
    names = [f.name for f in dataclasses.fields(Scenario)]
    robot_names = [f.name for f in dataclasses.fields(RobotSpec)]
    robot_overrides = {k: overrides.pop(k) for k in list(overrides) if k in robot_names}
    for key in overrides:
        if key not in names:
            hint = did_you_mean(key, names + robot_names)
            raise UnknownFieldError(
                f"unknown scenario field {key!r} (got an unexpected keyword argument {key!r}){hint}"
            )
    if isinstance(overrides.get("robot"), Mapping):
        overrides["robot"] = _replace_fields(base.robot, overrides["robot"], "robot")
    if isinstance(overrides.get("layout"), Mapping):
        layout = overrides["layout"]
        overrides["layout"] = _replace_fields(base.layout or RandomLayout(), layout, "layout")
    if robot_overrides:
        robot = overrides.get("robot", base.robot)
        if not isinstance(robot, RobotSpec):
            raise ValueError(f"scenario.robot={robot!r}: expected a RobotSpec or a mapping")
        overrides["robot"] = _replace_fields(robot, robot_overrides, "robot")
    for key in ("start", "goal", "payload_size"):
        if key in overrides:
            overrides[key] = _floats(overrides[key])
    if "noise" in overrides:
        overrides["noise"] = resolve_noise(overrides["noise"])
    if isinstance(overrides.get("reward"), Mapping):
        overrides["reward"] = _reward_with(base.reward, overrides["reward"])
    if _is_sequence(overrides.get("events")):
        overrides["events"] = tuple(_event(e) for e in overrides["events"])
    if "obstacles" in overrides:
        obstacles = overrides["obstacles"]
        if _is_sequence(obstacles):
            overrides["obstacles"] = tuple(_floats(o) for o in obstacles)
    return dataclasses.replace(base, **overrides)
