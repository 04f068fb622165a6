"""ONE pure kinematic run -> its metrics record: what `mrcap simulate --world kinematic`, a
`mrcap sweep` kinematic trial and `mrcap bench` all run.

1. A `KinematicTask` says what runs: start, goal, point obstacles (the centres), the formation,
   the wheels and an optional push. `scenario_task` builds it from a `Scenario` (a random
   `layout` drawn from the seed as `TransportEnv.reset(seed=seed)` draws it), with notes on
   what of the scenario the pure simulation does not model.
2. `run` drives `pure_simulation.simulate` with any `Planner` and returns a `KinematicRun`:
   the simulator's result and the record (below).
3. `run_scenario` is both for a scenario and a planner method name (`make_planner`).

The record has the per-episode keys of `mrcap evaluate` (`metrics.summarize_episode` and the
step counts), then :data:`KINEMATIC_KEYS`. Times are plan times k Ts, the planner's motion
model; the optimisation time is the wall time of the whole k-loop (the paper's measure).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mrcap_env.metrics import episode as metrics
from mrcap_env.scenario import formations
from mrcap_env.scenario.config import Disturbance as ScenarioDisturbance
from mrcap_env.scenario.config import RobotFailure, Scenario
from mrcap_env.scenario.files import StepDisturbance, plan_step_at
from mrcap_env.scenario.layout import seeded_layout
from policies.kinematic.pure_simulation import Disturbance, KinematicResult, simulate
from policies.kinematic.staged_motion import DriveParams
from policies.planning.factory import scenario_planner
from policies.planning.params import FactorGraphParams, factor_graph_overrides
from policies.planning.protocol import Planner

KINEMATIC_KEYS = ("min_obstacle_distance_m", "collision", "paper_collision",
                  "paper_min_obstacle_distance_m", "formation_rotations",
                  "lm_iterations", "centroid_xy", "solve_time_s", "solver_iterations",
                  "statuses")  # fmt: skip
"""Keys a kinematic record has beyond `mrcap evaluate`'s: clearance of the executed path to the
centres and the 0.5 m collision check along it, the paper's same check on the samples alone
(Table I), payload turns, per-step solver iterations, the centroid path
(N+1, 2) [m], the planner calls' summed time [s] and iterations, and the count of each
planner status."""


@dataclass(frozen=True)
class KinematicTask:
    """What a pure kinematic run simulates.

    Attributes:
        start: Start pose (3,) [m, m, rad].
        goal: Goal pose (3,) [m, m, rad]; its heading is ignored.
        obstacles: Obstacles (M, 3) (x, y, radius) [m]; the simulation uses their centres.
        formation: Rows (R_i [m], ψ_i [rad]) of robot i about the centroid, (I, 2).
        drive: Wheel radius, track and payload-rotation threshold.
        disturbance: A push of every robot after a plan step, or None.
        goal_tolerance: Success radius [m].
        notes: What of the source scenario the pure simulation does not model.
    """

    start: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray
    formation: np.ndarray
    drive: DriveParams = field(default_factory=DriveParams)
    disturbance: Disturbance | None = None
    goal_tolerance: float = Scenario.goal_tolerance
    notes: tuple[str, ...] = ()

    @property
    def centres(self) -> np.ndarray:
        """The paper's point obstacles (M, 2) [m]."""
        return self.obstacles[:, :2]


@dataclass(frozen=True)
class KinematicRun:
    """A pure-simulation episode: what ran, with which planner, the result and its record."""

    task: KinematicTask
    params: FactorGraphParams
    """The factor graph's parameters (an MPC's N, Ts and radii follow them)."""
    planner: Planner
    result: KinematicResult
    record: dict[str, Any]
    """The metrics (see the module docstring)."""

    # The task's fields, as `mrcap simulate` reads them.
    @property
    def start(self) -> np.ndarray:
        return self.task.start

    @property
    def goal(self) -> np.ndarray:
        return self.task.goal

    @property
    def obstacles(self) -> np.ndarray:
        return self.task.obstacles

    @property
    def disturbance(self) -> Disturbance | None:
        return self.task.disturbance

    @property
    def notes(self) -> list[str]:
        return list(self.task.notes)


def kinematic_params(scenario: Scenario) -> FactorGraphParams:
    """The planner of the paper's pure simulation for a scenario.

    The authors' parameters (a 0.5 m system disc, their obstacle gating); a set
    `system_radius` replaces the disc, with the safety radius in the paper's ratio to it;
    then the scenario's planner overrides.
    """
    paper = FactorGraphParams()
    values: dict[str, Any] = {}
    if scenario.system_radius is not None:
        ratio = paper.safety_radius / paper.system_radius
        values.update(system_radius=scenario.system_radius,
                      safety_radius=ratio * scenario.system_radius)  # fmt: skip
    values.update(factor_graph_overrides(scenario.planner))
    return FactorGraphParams(**values)


def kinematic_disturbance(
    scenario: Scenario, params: FactorGraphParams
) -> tuple[Disturbance | None, list[str]]:
    """The scenario's push in the pure simulation, and notes on what of it is not applied.

    A ``step`` is used as given; a ``time`` alone falls in `plan_step_at` (after the last plan
    step: not applied).

    Raises:
        ValueError: More than one disturbance, or a ``step`` >= N.
    """
    shifts = [e for e in scenario.events if isinstance(e, ScenarioDisturbance)]
    if not shifts:
        return None, []
    if len(shifts) > 1:
        raise ValueError(f"disturbance: the pure simulation applies one disturbance, scenario "
                         f"{scenario.name!r} has {len(shifts)}")  # fmt: skip
    event, notes = shifts[0], []
    if any(event.impulse):
        notes.append("the pure simulation has no payload dynamics; the impulse is not applied")
    if isinstance(event, StepDisturbance):
        if event.step >= params.N:
            raise ValueError(f"disturbance.step={event.step}: must be < planner N={params.N}")
        return Disturbance(event.step, event.dx, event.dy), notes
    step = plan_step_at(event.time, params.Ts)
    if step >= params.N:
        notes.append(f"disturbance.time={event.time} s is after the last plan step; "
                     "not applied")  # fmt: skip
        return None, notes
    notes.append(f"disturbance.time={event.time} s applied after plan step {step}")
    return Disturbance(step, event.dx, event.dy), notes


def scenario_task(scenario: Scenario, params: FactorGraphParams, seed: int = 0) -> KinematicTask:
    """The pure-simulation task of a scenario (ValueError if its push cannot be applied).

    Args:
        scenario: The scenario; a random `layout` is drawn from `seed`.
        params: The planner parameters (N and Ts place a timed push).
        seed: Seed of a random layout.
    """
    start, goal, obstacles = seeded_layout(scenario, seed, jitter=False)
    disturbance, notes = kinematic_disturbance(scenario, params)
    if any(isinstance(e, RobotFailure) for e in scenario.events):
        notes.append("the pure simulation has no robot failures; `failure` is not applied")
    if scenario.start_jitter > 0:
        notes.append("the pure simulation starts at `start` exactly (no start_jitter)")
    if scenario.checks == "kinematic":
        notes.append(
            "checks applied: the scenario's fields and the planner's; not applied (physics "
            "world only): robots apart, the team clear of every obstacle"
        )
    formation = formations.resolve(scenario.formation, scenario.n_robots, scenario.robot.radius)
    return KinematicTask(
        start=start, goal=goal, obstacles=obstacles, formation=np.asarray(formation),
        drive=DriveParams(wheel_radius=scenario.robot.wheel_radius, track=scenario.robot.track),
        disturbance=disturbance, goal_tolerance=scenario.goal_tolerance, notes=tuple(notes),
    )  # fmt: skip


def run(task: KinematicTask, planner: Planner, params: FactorGraphParams) -> KinematicRun:
    """Simulate `task` with `planner` and make its record (keys: module docstring).

    Args:
        task: What runs.
        planner: Any centroid planner; its ``params`` give N and Ts.
        params: The factor graph's parameters the planner was built from (kept in the run).
    """
    wall = time.perf_counter()
    result = simulate(task.start, task.goal, task.centres, task.formation,
                      disturbance=task.disturbance, drive=task.drive,
                      planner=planner)  # fmt: skip
    wall = time.perf_counter() - wall
    record = _record(result, task, planner.params.Ts)
    record["wall_time_s"] = wall
    return KinematicRun(task=task, params=params, planner=planner, result=result, record=record)


def run_scenario(
    scenario: Scenario,
    method: str = "fg",
    *,
    seed: int = 0,
    params: FactorGraphParams | None = None,
) -> KinematicRun:
    """One pure-simulation episode of `scenario` with the planner `method`.

    Args:
        scenario: The scenario (its ``planner`` section, ``planner.mpc`` for an MPC).
        method: A planner of `policies.planning.factory.PLANNERS` (``fg``, ``mpc-c:gf``, ...).
        seed: Seed of a random layout.
        params: The factor graph's parameters; default `kinematic_params(scenario)`.
    """
    params = kinematic_params(scenario) if params is None else params
    task = scenario_task(scenario, params, seed)
    out = run(task, scenario_planner(method, scenario, params), params)
    out.record["seed"] = seed
    return out


def _record(result: KinematicResult, task: KinematicTask, Ts: float) -> dict[str, Any]:
    xy, heading = result.centroid_poses[:, :2], result.centroid_poses[:, 2]
    goal, centres, N = task.goal[:2], task.centres, len(result.controls_xy)
    # The kinematic world's one collision test, the 0.5 m check along the executed path:
    # `collisions` counts its onsets, `collision` says whether there is any.
    contacts = metrics.path_collision_flags(xy, centres)
    trace = metrics.EpisodeTrace(
        times=Ts * np.arange(N + 1), centroid_xy=xy, centroid_heading=heading,
        robot_xy=result.robot_poses[..., :2], start_xy=task.start[:2], goal_xy=goal,
        goal_tolerance=task.goal_tolerance,
        success=metrics.distance_to_goal(xy[-1], goal) <= task.goal_tolerance,
        optimization_time_s=result.loop_time_s, reference_xy=result.reference_xy,
        obstacles=centres, contacts=contacts,
    )  # fmt: skip
    record: dict[str, Any] = metrics.summarize_episode(trace)
    record.update(
        steps=N, sim_time_s=float(trace.times[-1]),
        solver_failures=result.statuses.count("failed"), solver_plans=N, truncated=False,
        min_obstacle_distance_m=metrics.path_obstacle_distance(xy, centres),
        collision=bool(record["collisions"] > 0),
        paper_collision=metrics.paper_collision(xy, centres),
        paper_min_obstacle_distance_m=metrics.min_obstacle_distance(xy, centres),
        formation_rotations=metrics.formation_rotations(heading),
        lm_iterations=result.lm_iterations.tolist(), centroid_xy=xy.tolist(),
        solve_time_s=float(np.sum(result.solve_times_s)),
        solver_iterations=int(np.sum(result.lm_iterations)),
        statuses=dict(sorted(Counter(result.statuses).items())),
    )  # fmt: skip
    return record


__all__ = [
    "KINEMATIC_KEYS",
    "KinematicRun",
    "KinematicTask",
    "kinematic_disturbance",
    "kinematic_params",
    "run",
    "run_scenario",
    "scenario_task",
]
