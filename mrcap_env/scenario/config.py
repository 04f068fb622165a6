"""Scenario configuration: frozen, keyword-only dataclasses validated on construction.

Every length is in m, mass in kg, time in s, angle in rad, force in N.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario import formations

FormationSpec = str | tuple[tuple[float, float], ...]


class UnknownFieldError(UsageError, TypeError):
    """An unknown keyword argument: a `TypeError` worded as Python's own, and a `UsageError`."""


def _check(condition: bool, owner: str, name: str, value: Any, rule: str) -> None:
    if not condition:
        raise ValueError(f"{owner}.{name}={value!r}: {rule}")


def _finite(values: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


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
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            _check(
                math.isfinite(value) and value > 0, "robot", f.name, value, "must be finite and > 0"
            )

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

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = self.area
        _check(
            x1 > x0 and y1 > y0, "layout", "area", self.area, "needs x_max > x_min, y_max > y_min"
        )
        _check(self.min_distance > 0, "layout", "min_distance", self.min_distance, "> 0")
        lo, hi = self.n_obstacles
        _check(0 <= lo <= hi, "layout", "n_obstacles", self.n_obstacles, "needs 0 <= low <= high")
        rlo, rhi = self.obstacle_radius
        _check(
            0 < rlo <= rhi,
            "layout",
            "obstacle_radius",
            self.obstacle_radius,
            "needs 0 < low <= high",
        )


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

    def __post_init__(self) -> None:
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

    def __post_init__(self) -> None:
        own = "scenario"
        _check(
            isinstance(self.n_robots, int | np.integer)
            and not isinstance(self.n_robots, bool)
            and self.n_robots >= 1,
            own,
            "n_robots",
            self.n_robots,
            "must be an integer >= 1",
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
        for name in (
            "payload_mass",
            "friction",
            "joint_max_force",
            "dt",
            "control_period",
            "time_limit",
            "goal_tolerance",
            "settle_speed",
        ):
            value = getattr(self, name)
            _check(math.isfinite(value) and value > 0, own, name, value, "must be finite and > 0")
        _check(self.start_jitter >= 0, own, "start_jitter", self.start_jitter, ">= 0")
        ratio = self.control_period / self.dt
        _check(
            abs(ratio - round(ratio)) < 1e-9,
            own,
            "control_period",
            self.control_period,
            f"must be a whole multiple of dt={self.dt}",
        )
        _check(self.n_obstacle_obs >= 0, own, "n_obstacle_obs", self.n_obstacle_obs, ">= 0")
        if self.payload_size is not None:
            _check(
                len(self.payload_size) == 2 and min(self.payload_size) > 0,
                own,
                "payload_size",
                self.payload_size,
                "must be two sizes > 0",
            )
        if self.system_radius is not None:
            _check(self.system_radius > 0, own, "system_radius", self.system_radius, "> 0")
        for i, obstacle in enumerate(self.obstacles):
            _check(
                len(obstacle) == 3 and _finite(obstacle) and obstacle[2] > 0,
                own,
                f"obstacles[{i}]",
                obstacle,
                "must be (x, y, radius > 0)",
            )
        offsets = formations.resolve(self.formation, self.n_robots, self.robot.radius)
        formations.check_no_overlap(offsets, self.robot.radius)
        for event in self.events:
            if isinstance(event, RobotFailure):
                _check(
                    event.robot < self.n_robots,
                    own,
                    "events",
                    event,
                    f"robot index must be < n_robots={self.n_robots}",
                )
        if self.layout is None:
            self.check_layout(
                np.asarray(self.start),
                np.asarray(self.goal),
                np.asarray(self.obstacles, dtype=float).reshape(-1, 3),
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
    if robot_overrides:
        overrides["robot"] = dataclasses.replace(
            overrides.get("robot", base.robot), **robot_overrides
        )
    for key in ("start", "goal", "payload_size"):
        if key in overrides and overrides[key] is not None:
            overrides[key] = tuple(float(v) for v in overrides[key])
    if "obstacles" in overrides:
        overrides["obstacles"] = tuple(tuple(float(v) for v in o) for o in overrides["obstacles"])
    return dataclasses.replace(base, **overrides)
