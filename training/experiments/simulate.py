"""`mrcap simulate FILE`: one episode of a scenario, in the paper's pure simulation or on physics.

| `--world` | what runs | planner parameters |
|---|---|---|
| `kinematic` | `policies.kinematic.pure_simulation.simulate`: point obstacles (the centres), the staged pivot/arc/translate motion of the scenario's formation and wheels, the straight reference | `kinematic_params`: the paper's |
| `physics` | the Pymunk world (`TransportEnv`) with the expert in closed loop (`run_episode`) | `planner_params`, as `mrcap evaluate` |

Both take the scenario's planner overrides, and build the planner of `--policy` (`fg`,
`mpc-c`, `mpc-p`, the MPCs optionally `:g` or `:gf`) with `make_policy`. The record has the
per-episode keys of `mrcap evaluate`; a kinematic one also `min_obstacle_distance_m`,
`collision`, `formation_rotations`, `lm_iterations` and `centroid_xy`. Kinematic times are
plan times k Ts, the planner's motion model; its optimisation time is the wall time of the
whole k-loop (the paper's measure, as in `mrcap bench`).
"""  # noqa: E501

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics import episode as metrics
from mrcap_env.scenario import formations
from mrcap_env.scenario.config import Disturbance, RobotFailure, Scenario
from mrcap_env.scenario.files import StepDisturbance, plan_step_at
from mrcap_env.scenario.presets import sample_layout
from policies.catalog import make_policy
from policies.kinematic import pure_simulation
from policies.kinematic.pure_simulation import KinematicResult
from policies.kinematic.staged_motion import DriveParams
from policies.planning.params import FactorGraphParams, factor_graph_overrides
from training.common.scenarios import check_planner
from training.experiments.rollout import Episode, run_episode

WORLDS = ("kinematic", "physics")
POLICIES = ("fg", "mpc-c", "mpc-p")
KINEMATIC_KEYS = ("min_obstacle_distance_m", "collision", "formation_rotations",
                  "lm_iterations", "centroid_xy")  # fmt: skip
"""Keys a kinematic record has beyond `mrcap evaluate`'s."""


@dataclass
class KinematicRun:
    """A pure-simulation episode: the simulator's result, its record and what it ran on.

    Attributes:
        result: The simulator's output.
        record: The metrics (see the module docstring).
        params: The planner parameters.
        start: Start pose (3,) [m, m, rad].
        goal: Goal pose (3,) [m, m, rad].
        obstacles: Obstacles (M, 3) [m]; the simulation used their centres.
        disturbance: The applied shift (after plan step `step`, by dx, dy [m]), or None.
        notes: What of the scenario the pure simulation does not model.
    """

    result: KinematicResult
    record: dict[str, Any]
    params: FactorGraphParams
    start: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray
    disturbance: pure_simulation.Disturbance | None
    notes: list[str]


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


def run_kinematic(scenario: Scenario, policy: str = "fg", *, seed: int = 0) -> KinematicRun:
    """One pure-simulation episode of `scenario` with the planner of `policy`.

    Args:
        scenario: The scenario; a random `layout` is drawn from `seed` as `TransportEnv`
            draws it at `reset(seed=seed)`.
        policy: `fg`, `mpc-c` or `mpc-p` (the MPCs optionally `:g` or `:gf`).
        seed: Seed of a random layout.
    """
    _check_policy(policy)
    check_planner(scenario)
    start, goal, obstacles = _layout(scenario, seed)
    params = kinematic_params(scenario)
    notes: list[str] = []
    disturbance = _kinematic_disturbance(scenario, params, notes)
    if any(isinstance(e, RobotFailure) for e in scenario.events):
        notes.append("the pure simulation has no robot failures; `failure` is not applied")
    if scenario.start_jitter > 0:
        notes.append("the pure simulation starts at `start` exactly (no start_jitter)")
    formation = formations.resolve(scenario.formation, scenario.n_robots, scenario.robot.radius)
    drive = DriveParams(wheel_radius=scenario.robot.wheel_radius, track=scenario.robot.track)
    wall = time.perf_counter()
    result = pure_simulation.simulate(start, goal, obstacles[:, :2], formation,
                                      disturbance=disturbance, drive=drive,
                                      planner=_planner(policy, scenario, params))  # fmt: skip
    wall = time.perf_counter() - wall
    record = _kinematic_record(result, scenario, params, start, goal, obstacles[:, :2])
    record.update(seed=seed, wall_time_s=wall)
    return KinematicRun(result, record, params, start, goal, obstacles, disturbance, notes)


def run_physics(
    scenario: Scenario, policy: str = "fg", *, seed: int = 0, mode: str = "paper",
    reference: str = "corridor",
) -> tuple[Episode, Any]:  # fmt: skip
    """One closed-loop episode of the expert with the planner of `policy` on the physics world.

    Returns:
        The episode (`run_episode`) and the policy.
    """
    _check_policy(policy)
    check_planner(scenario)
    env = TransportEnv(scenario)
    try:
        agent = make_policy(policy, scenario, mode=mode, reference=reference)
        return run_episode(env, agent, seed), agent
    finally:
        env.close()


# --------------------------------------------------------------------------- helpers


def _check_policy(policy: str) -> None:
    name, _, arg = policy.partition(":")
    if name not in POLICIES or (name == "fg" and arg):
        raise ValueError(f"--policy {policy!r}: choose fg, mpc-c or mpc-p "
                         "(the MPCs optionally :g or :gf)")  # fmt: skip


def _planner(policy: str, scenario: Scenario, params: FactorGraphParams) -> Any:
    """The centroid planner of `policy` with exactly `params`, as the registry builds it."""
    pinned = dataclasses.replace(scenario, planner=dataclasses.asdict(params))
    return make_policy(policy, pinned).planner


def _layout(scenario: Scenario, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if scenario.layout is not None:
        rng, _ = seeding.np_random(seed)  # as `TransportEnv.reset(seed=seed)`
        return sample_layout(scenario, rng)
    obstacles = np.asarray(scenario.obstacles, dtype=float).reshape(-1, 3)
    return (
        np.asarray(scenario.start, dtype=float),
        np.asarray(scenario.goal, dtype=float),
        obstacles,
    )


def _kinematic_disturbance(
    scenario: Scenario, params: FactorGraphParams, notes: list[str]
) -> pure_simulation.Disturbance | None:
    """The scenario's disturbance in the pure simulation; a `time` alone gives `plan_step_at`."""
    shifts = [e for e in scenario.events if isinstance(e, Disturbance)]
    if not shifts:
        return None
    if len(shifts) > 1:
        raise ValueError(f"disturbance: the pure simulation applies one disturbance, the "
                         f"scenario has {len(shifts)}")  # fmt: skip
    event = shifts[0]
    if any(event.impulse):
        notes.append("the pure simulation has no payload dynamics; the impulse is not applied")
    if isinstance(event, StepDisturbance):  # its step is < N (`check_planner`)
        return pure_simulation.Disturbance(event.step, event.dx, event.dy)
    step = plan_step_at(event.time, params.Ts)
    if step >= params.N:
        notes.append(f"disturbance.time={event.time} s is after the last plan step; "
                     "not applied")  # fmt: skip
        return None
    notes.append(f"disturbance.time={event.time} s applied after plan step {step}")
    return pure_simulation.Disturbance(step, event.dx, event.dy)


def _kinematic_record(
    result: KinematicResult, scenario: Scenario, params: FactorGraphParams, start: np.ndarray,
    goal: np.ndarray, centres: np.ndarray,
) -> dict[str, Any]:  # fmt: skip
    xy, heading = result.centroid_poses[:, :2], result.centroid_poses[:, 2]
    N = len(result.controls_xy)
    reached = metrics.distance_to_goal(xy[-1], goal[:2]) <= scenario.goal_tolerance
    trace = metrics.EpisodeTrace(
        times=params.Ts * np.arange(N + 1), centroid_xy=xy, centroid_heading=heading,
        robot_xy=result.robot_poses[..., :2], start_xy=start[:2], goal_xy=goal[:2],
        goal_tolerance=scenario.goal_tolerance, success=reached,
        optimization_time_s=result.loop_time_s, reference_xy=result.reference_xy,
        obstacles=centres,
    )  # fmt: skip
    record: dict[str, Any] = metrics.summarize_episode(trace)
    record.update(
        steps=N, sim_time_s=float(trace.times[-1]),
        solver_failures=result.statuses.count("failed"), solver_plans=N, truncated=False,
        min_obstacle_distance_m=metrics.min_obstacle_distance(xy, centres),
        collision=metrics.paper_collision(xy, centres),
        formation_rotations=metrics.formation_rotations(heading),
        lm_iterations=result.lm_iterations.tolist(), centroid_xy=xy.tolist(),
    )  # fmt: skip
    return record
