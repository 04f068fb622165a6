"""The MR.CAP factor-graph expert as a closed-loop policy on `mrcap/Transport-v0`.

It sees what a learner sees: the observation (decoded by the env's `ObservationLayout`) and the
scenario config (formation, robot model, planner overrides). Positions are taken in a frame
centred on the goal with the world's axes, so nothing absolute is needed.

Two modes share one planner (`CentroidPlanner`, re-solved from the measured centroid at every
plan step of duration Ts, shrinking horizon to the terminal step N):

* ``"paper"``: the paper's staged motion with feedback, as the authors' ROS mode runs it:
  pivot to the tangent and arc about the centroid when the heading error exceeds 10 deg,
  pivot to the travel direction (until aligned within 0.03 rad), then drive straight until the
  centroid reaches the next planned pose.
* ``"continuous"``: every robot tracks its attachment point's velocity under the planned payload
  twist at once (feedforward plus position feedback toward the plan), with no stop-and-pivot;
  the payload keeps its start heading.

After step N both modes correct toward the goal until the env reports success.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from mrcap_env import kinematics
from mrcap_env.errors import did_you_mean
from mrcap_env.metrics.episode import ROTATION_THRESHOLD_DEG
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.corridor import grid_path, resample
from mrcap_env.scenario.presets import make_scenario
from policies.planning.factor_graph import PlanResult, straight_reference
from policies.planning.factory import make_planner
from policies.planning.params import FactorGraphParams, factor_graph_overrides
from policies.planning.protocol import Planner
from policies.planning.references import SHAPES, shaped_reference

Mode = Literal["paper", "continuous"]
Reference = Literal["straight", "corridor", "sine", "circle"]
REFERENCES: tuple[str, ...] = get_args(Reference)
ROTATION_THRESHOLD = np.deg2rad(ROTATION_THRESHOLD_DEG)
"""Payload heading error above which the formation is rotated first [rad]."""


@dataclass(frozen=True, kw_only=True)
class ControllerGains:
    """Feedback of the closed-loop expert."""

    pivot_tolerance: float = 0.03
    """Robots count as aligned within this heading error [rad] (the authors' ROS value)."""
    arc_tolerance: float = 0.02
    """The payload rotation phase ends within this heading error [rad]."""
    position_tolerance: float = 0.005
    """A translation ends within this distance of its target [m]."""
    position_gain: float = 0.5
    """Payload position feedback [1/s]."""
    heading_gain: float = 2.0
    """Payload heading feedback [1/s]."""
    phase_timeout: float = 30.0
    """A pivot or arc that takes longer is abandoned (and counted) [s]."""
    min_speed: float = 0.02
    """Slowest translation speed, so a tiny planned step still finishes [m/s]."""
    min_rotation_step: float = 0.05
    """Shorter moves never rotate the formation (their direction is mostly noise) [m]."""


def planner_params(scenario: Scenario, **overrides: Any) -> FactorGraphParams:
    """Planner parameters for a scenario.

    The code's defaults, except: the team's system radius (safety radius half of it, the
    paper's 0.25 / 0.5 ratio) and obstacle gating that does not depend on the direction of
    travel (docs/design-notes.md, "Obstacle gating"); then the scenario's own overrides.
    """
    system = scenario.planner_system_radius
    values: dict[str, Any] = {
        "system_radius": system,
        "safety_radius": 0.5 * system,
        "obstacle_gating": "symmetric",
    }
    values.update(factor_graph_overrides(scenario.planner))
    values.update(overrides)
    return FactorGraphParams(**values)


@dataclass
class _Episode:
    """What the expert remembers within an episode."""

    reference: np.ndarray
    u_ref: np.ndarray
    plan: np.ndarray
    k: int = 0
    phase: str = "plan"
    phase_time: float = 0.0
    target: np.ndarray = field(default_factory=lambda: np.zeros(2))
    heading_target: float = 0.0
    robot_targets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_start_time: float = 0.0
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    direction: float = 0.0
    start_heading: float = 0.0


class PlannerExpert:
    """MR.CAP planner + robot controller: `expert(obs) -> action` for `mrcap/Transport-v0`,
    around any centroid planner (the factor graph by default, an MPC or HQP if given).

    Args:
        scenario: Preset name or `Scenario` the env runs (its geometry and planner overrides).
        mode: ``"paper"`` (staged pivot / arc / translate) or ``"continuous"``.
        reference: ``"corridor"`` (default, beyond the paper: a grid search for a corridor
            that fits the team's system radius seeds the reference, so the local optimiser is
            not caught between obstacles; it is the straight line when that is free, and the
            fallback when there is no corridor) or ``"straight"`` (the paper's initial path),
            ``"sine"`` or ``"circle"`` (the authors' GUI shapes, `policies.planning.references`).
        action_mode: The env's action mode, ``"wheels"`` or ``"twist"`` (continuous only).
        params: Planner parameters; default `planner_params(scenario)`.
        gains: Feedback gains.
        planner: The centroid planner (a `policies.planning.protocol.Planner`, e.g. from
            `policies.planning.factory.make_planner`), whose `params.N` and `params.Ts` equal
            `params`'. Default: the factor graph with `params`.

    After each call `last_info` holds the latest solver status, iterations, cost and solve
    time; `stats` counts solver statuses and abandoned phases over the episode, and sums the
    solver's and the corridor search's times [s].
    """

    def __init__(
        self,
        scenario: str | Scenario = "exp1",
        *,
        mode: Mode = "paper",
        reference: Reference = "corridor",
        action_mode: str = "wheels",
        params: FactorGraphParams | None = None,
        gains: ControllerGains | None = None,
        planner: Planner | None = None,
    ) -> None:
        self.scenario = make_scenario(scenario) if isinstance(scenario, str) else scenario
        if mode not in ("paper", "continuous"):
            raise ValueError(f"mode={mode!r}: must be 'paper' or 'continuous'")
        if action_mode not in ("wheels", "twist"):
            raise ValueError(f"action_mode={action_mode!r}: must be 'wheels' or 'twist'")
        if mode == "paper" and action_mode == "twist":
            raise ValueError(
                "mode='paper' pivots robots in place, which needs action_mode='wheels'"
            )
        if reference not in REFERENCES:
            raise ValueError(
                f"reference={reference!r} unknown{did_you_mean(reference, REFERENCES)}"
            )
        self.mode = mode
        self.reference = reference
        self.action_mode = action_mode
        self.params = params or planner_params(self.scenario)
        self.gains = gains or ControllerGains()
        self.planner = make_planner("fg", self.params) if planner is None else planner
        horizon = (self.planner.params.N, self.planner.params.Ts)
        if horizon != (self.params.N, self.params.Ts):
            raise ValueError(
                f"planner (N, Ts) = {horizon} differs from params' "
                f"{(self.params.N, self.params.Ts)}"
            )
        self.layout = ObservationLayout(self.scenario.n_robots, self.scenario.n_obstacle_obs)
        self.dt = self.scenario.control_period
        self.last_info: dict[str, Any] = {}
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget the episode (the expert itself is deterministic; `seed` is accepted for API
        symmetry)."""
        self._episode: _Episode | None = None
        self.last_plan: np.ndarray | None = None
        self.stats = {
            "plans": 0,
            "failed": 0,
            "not_converged": 0,
            "timeouts": 0,
            "solve_time_s": 0.0,
            "corridor_time_s": 0.0,
        }
        self.last_info = {}

    # Policy -------------------------------------------------------------------------------------

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Normalised action for the env's action mode."""
        view = self._view(obs)
        if self._episode is None:
            self._start_episode(view)
        wheels, twist = self._control(view)
        return self._normalise(wheels, twist)

    def label(self, obs: np.ndarray) -> np.ndarray:
        """The expert's action for any observation, from the observation alone (for DAgger).

        Stateless: it plans once as the continuous mode would at this time (plan step
        k = t // Ts, the reference as the previous plan) and leaves the episode state intact.
        """
        view = self._view(obs)
        saved = (self._episode, self.last_plan, dict(self.stats), self.last_info)
        try:
            self._start_episode(view)
            ep = self._episode
            t = view["time"]
            ep.k = min(int(t // self.params.Ts), self.params.N)
            if ep.k < self.params.N:
                ep.velocity = self._replan(view).controls_xy[ep.k]
                ep.step_start_time = t - ep.k * self.params.Ts
                ep.phase = "track"
            twist = self._continuous_twist(view)
            return self._normalise(self._twist_to_wheels(view, twist), twist)
        finally:
            self._episode, self.last_plan, self.stats, self.last_info = saved

    def _normalise(self, wheels: np.ndarray, twist: np.ndarray) -> np.ndarray:
        if self.action_mode == "twist":
            limits = self.scenario.twist_limits
            return np.clip(twist / limits, -1.0, 1.0).astype(np.float32)
        limit = self.scenario.robot.max_wheel_speed
        return np.clip(wheels / limit, -1.0, 1.0).reshape(-1).astype(np.float32)

    def _view(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        obs, layout = np.asarray(obs, dtype=np.float64), self.layout
        return {
            "position": layout.payload_position(obs),
            "heading": float(layout.heading(obs)),
            "twist": layout.get(obs, "payload_twist"),
            "start": layout.start_position(obs),
            "robot_offset": layout.get(obs, "robot_offset"),
            "robot_heading": layout.angle(obs, "robot_heading"),
            "alive": layout.flag(obs, "robot_alive"),
            "obstacles": layout.obstacle_circles(obs),
            "time": float(layout.elapsed_time(obs, self.scenario.time_limit)),
        }

    def _start_episode(self, view: dict[str, np.ndarray]) -> None:
        N, T = self.params.N, self.params.Ts
        reference, u_ref = straight_reference(view["start"], np.zeros(2), N, T)
        if self.reference == "corridor":
            started = time.perf_counter()
            path = self._corridor(view)
            self.stats["corridor_time_s"] += time.perf_counter() - started
            if path is not None:
                reference = resample(path, N + 1)
                u_ref = np.diff(reference, axis=0) / T
        elif self.reference in SHAPES:
            reference, u_ref = shaped_reference(self.reference, view["start"], np.zeros(2), N, T)
        self._episode = _Episode(
            reference=reference, u_ref=u_ref, plan=reference.copy(), start_heading=view["heading"]
        )

    def _corridor(self, view: dict[str, np.ndarray]) -> np.ndarray | None:
        points = np.vstack([view["start"], np.zeros(2), view["obstacles"][:, :2]])
        margin = self.params.system_radius + 2.0
        area = (*(points.min(axis=0) - margin), *(points.max(axis=0) + margin))
        return grid_path(
            view["start"], np.zeros(2), view["obstacles"], self.params.system_radius, area
        )

    # Planning -----------------------------------------------------------------------------------

    def _replan(self, view: dict[str, np.ndarray]) -> PlanResult:
        ep = self._episode
        result = self.planner.plan(
            ep.k, view["position"], ep.plan, ep.reference, ep.u_ref, view["obstacles"]
        )
        self.stats["plans"] += 1
        self.stats["solve_time_s"] += result.solve_time_s
        if result.status in ("failed", "not_converged"):
            self.stats[result.status] += 1
        if result.status != "failed":
            ep.plan = result.poses_xy
        self.last_plan = ep.plan[ep.k :]
        self.last_info = {
            "status": result.status,
            "iterations": result.iterations,
            "cost": result.final_error,
            "solve_time_s": result.solve_time_s,
            "k": ep.k,
            **getattr(result, "solver_info", {}),
        }
        return result

    # Control ------------------------------------------------------------------------------------

    def _control(self, view: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        ep = self._episode
        if self.mode == "continuous":
            twist = self._continuous_twist(view)
            return self._twist_to_wheels(view, twist), twist
        for _ in range(6):  # phases that finish at once fall through to the next
            wheels = self._paper_phase(view)
            if wheels is not None:
                ep.phase_time += self.dt
                return wheels, np.zeros(3)
        return np.zeros((self.scenario.n_robots, 2)), np.zeros(3)

    def _continuous_twist(self, view: dict[str, np.ndarray]) -> np.ndarray:
        ep = self._episode
        g = self.gains
        N, T = self.params.N, self.params.Ts
        if ep.k < N and ep.phase == "plan":
            result = self._replan(view)
            ep.velocity = result.controls_xy[ep.k]
            ep.step_start_time = 0.0
            ep.phase = "track"
        if ep.k < N:
            alpha = min(ep.step_start_time / T, 1.0)
            target = ep.plan[ep.k] + alpha * (ep.plan[ep.k + 1] - ep.plan[ep.k])
            velocity = ep.velocity + g.position_gain * (target - view["position"])
            ep.step_start_time += self.dt
            if ep.step_start_time >= T - 1e-9:
                ep.k += 1
                ep.phase = "plan"
        else:
            velocity = self._approach_velocity(view, np.zeros(2))
        yaw = g.heading_gain * kinematics.wrap_angle(ep.start_heading - view["heading"])
        return np.array([velocity[0], velocity[1], float(yaw)])

    def _approach_velocity(self, view: dict[str, np.ndarray], target: np.ndarray) -> np.ndarray:
        """Proportional velocity toward a target, capped at the wheel speed limit [m/s]."""
        error = target - view["position"]
        velocity = self.gains.position_gain * 2.0 * error
        speed = np.hypot(*velocity)
        cap = 0.5 * self.scenario.robot.max_speed
        return velocity * min(1.0, cap / max(speed, 1e-12))

    def _twist_to_wheels(self, view: dict[str, np.ndarray], twist: np.ndarray) -> np.ndarray:
        robot = self.scenario.robot
        velocities = kinematics.attachment_velocities(
            view["heading"], twist, self.scenario.formation_offsets
        )
        wheels = kinematics.track_point_velocity(
            view["robot_heading"],
            velocities,
            twist[2],
            robot.wheel_radius,
            robot.track,
            robot.max_wheel_speed,
        )
        wheels[~view["alive"]] = 0.0
        return wheels

    def _pivot(self, view: dict[str, np.ndarray], targets: np.ndarray) -> np.ndarray | None:
        """Wheel speeds that turn robots to `targets`, or None once all alive robots are there."""
        robot = self.scenario.robot
        error = kinematics.wrap_angle(targets - view["robot_heading"])
        aligned = np.abs(error[view["alive"]]).max(initial=0.0) < self.gains.pivot_tolerance
        if aligned or self._timed_out():
            return None
        wheels = kinematics.pivot_wheels(
            view["robot_heading"], targets, robot.wheel_radius, robot.track, robot.max_wheel_speed
        )
        wheels[~view["alive"]] = 0.0
        return wheels

    def _timed_out(self) -> bool:
        if self._episode.phase_time > self.gains.phase_timeout:
            self.stats["timeouts"] += 1
            return True
        return False

    def _next(self, phase: str) -> None:
        self._episode.phase = phase
        self._episode.phase_time = 0.0

    def _paper_phase(self, view: dict[str, np.ndarray]) -> np.ndarray | None:
        """One control period of the staged motion; None when the phase just ended."""
        ep = self._episode
        g = self.gains
        if ep.phase == "plan":
            if ep.k < self.params.N:
                result = self._replan(view)
                ep.target = result.poses_xy[ep.k + 1].copy()
            else:
                ep.target = np.zeros(2)
                if np.hypot(*view["position"]) <= 0.5 * self.scenario.goal_tolerance:
                    self._next("hold")
                    return None
            travel = ep.target - view["position"]
            direction = float(np.arctan2(travel[1], travel[0]))
            turn = float(kinematics.wrap_angle(direction - view["heading"]))
            ep.heading_target = view["heading"] + turn
            bearings = np.arctan2(view["robot_offset"][:, 1], view["robot_offset"][:, 0])
            ep.robot_targets = view["heading"] + bearings + np.sign(turn) * np.pi / 2
            ep.direction = direction
            rotate = abs(turn) > ROTATION_THRESHOLD and np.hypot(*travel) > g.min_rotation_step
            self._next("pivot_tangent" if rotate else "pivot_travel")
            return None
        if ep.phase == "pivot_tangent":
            wheels = self._pivot(view, ep.robot_targets)
            if wheels is None:
                self._next("arc")
            return wheels
        if ep.phase == "arc":
            error = float(kinematics.wrap_angle(ep.heading_target - view["heading"]))
            if abs(error) < g.arc_tolerance or self._timed_out():
                self._next("pivot_travel")
                return None
            cap = max(abs(error), ROTATION_THRESHOLD) / self.params.Ts
            yaw = float(np.clip(g.heading_gain * error, -cap, cap))
            return self._twist_to_wheels(view, np.array([0.0, 0.0, yaw]))
        if ep.phase == "pivot_travel":
            wheels = self._pivot(view, np.full(self.scenario.n_robots, ep.direction))
            if wheels is None:
                self._next("translate")
            return wheels
        if ep.phase == "translate":
            travel = ep.target - view["position"]
            ahead = float(travel @ np.array([np.cos(ep.direction), np.sin(ep.direction)]))
            if ahead < g.position_tolerance:
                if ep.k < self.params.N:
                    ep.k += 1
                self._next("plan")
                return None
            nominal = (
                np.hypot(*ep.u_ref[min(ep.k, self.params.N - 1)])
                if ep.k < self.params.N
                else g.min_speed
            )
            speed = float(
                np.clip(g.position_gain * 2.0 * ahead, g.min_speed / 4, max(nominal, g.min_speed))
            )
            velocity = speed * travel / max(np.hypot(*travel), 1e-12)
            return self._twist_to_wheels(view, np.array([velocity[0], velocity[1], 0.0]))
        # hold: at the goal; replan if pushed away.
        if np.hypot(*view["position"]) > self.scenario.goal_tolerance:
            self._next("plan")
            return None
        return np.zeros((self.scenario.n_robots, 2))


class BatchExpert:
    """One `PlannerExpert` per team, acting on a batch of observations at once.

    Each team plans on its own when its plan is due (`PlannerExpert`'s schedule); in the
    continuous mode with wheel actions the tracking of every acting team (the payload twist to
    each robot's wheels) is one NumPy call over all their robots. The actions equal those of
    calling each team's expert on its own row.

    Args:
        experts: Team b's expert; every team has the same number of robots.
    """

    def __init__(self, experts: list[PlannerExpert]) -> None:
        if not experts:
            raise ValueError("BatchExpert needs at least one expert")
        n = {e.scenario.n_robots for e in experts}
        if len(n) != 1:
            raise ValueError(f"the teams' experts have different robot counts {sorted(n)}")
        self.experts = list(experts)
        self.n_robots = n.pop()
        robots = [e.scenario.robot for e in experts]
        self._radius = np.repeat([r.wheel_radius for r in robots], self.n_robots)
        self._track = np.repeat([r.track for r in robots], self.n_robots)
        self._limit = np.repeat([r.max_wheel_speed for r in robots], self.n_robots)
        self._vectorised = all(
            e.mode == "continuous" and e.action_mode == "wheels" for e in experts
        )

    def __len__(self) -> int:
        return len(self.experts)

    def reset(self, b: int, seed: int | None = None) -> None:
        """Forget team b's episode."""
        self.experts[b].reset(seed=seed)

    def plans(self, b: int) -> int:
        """Plans team b's expert has made in its episode."""
        return self.experts[b].stats["plans"]

    def last_info(self, b: int) -> dict[str, Any]:
        """Team b's latest solver information."""
        return self.experts[b].last_info

    def __call__(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """(B, A) float32 normalised actions for observations (B, D); rows not `active` are 0."""
        obs = np.asarray(obs)
        active = np.ones(len(obs), bool) if active is None else np.asarray(active, bool)
        teams = np.flatnonzero(active)
        out = None
        if not self._vectorised:
            for b in teams:
                action = self.experts[b](obs[b])
                out = np.zeros((len(obs), action.size), np.float32) if out is None else out
                out[b] = action
            return np.zeros((len(obs), 0), np.float32) if out is None else out
        n = self.n_robots
        out = np.zeros((len(obs), 2 * n), np.float32)
        if not len(teams):
            return out
        headings, velocities, yaw, alive = [], [], [], []
        for b in teams:
            expert = self.experts[b]
            view = expert._view(obs[b])
            if expert._episode is None:
                expert._start_episode(view)
            twist = expert._continuous_twist(view)
            velocities.append(
                kinematics.attachment_velocities(
                    view["heading"], twist, expert.scenario.formation_offsets
                )
            )
            headings.append(view["robot_heading"])
            yaw.append(np.full(n, twist[2]))
            alive.append(view["alive"])
        slots = (teams[:, None] * n + np.arange(n)).reshape(-1)
        wheels = kinematics.track_point_velocity(
            np.concatenate(headings),
            np.concatenate(velocities),
            np.concatenate(yaw),
            self._radius[slots],
            self._track[slots],
            self._limit[slots][:, None],
        )
        wheels[~np.concatenate(alive)] = 0.0
        limit = self._limit[slots][:, None]
        out[teams] = np.clip(wheels / limit, -1.0, 1.0).reshape(len(teams), 2 * n)
        return out


FactorGraphExpert = PlannerExpert
"""The earlier name of `PlannerExpert`, kept for existing code."""
