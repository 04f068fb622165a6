"""The paper's "pure kinematic simulation" (Exp 1 and the scalability runs), as the code runs it.

For k = 0..N-1 the planner replans from the real centroid to the fixed goal, the first velocity
U[k] is executed by every robot through the staged pivot/arc/pivot/drive pipeline, an optional
disturbance shifts all robots, and the real centroid is refitted from the robots. "Real" equals
"modelled" here: the formation stays rigid and the centroid moves by exactly T·U[k].
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrcap_env.scenario.presets import EXP1_PAPER_GOAL, EXP1_PAPER_OBSTACLES, EXP1_PAPER_START
from policies.kinematic.staged_motion import (
    DriveParams,
    centroid_from_robots,
    formation_offsets,
    place_robots,
    staged_step,
    wrap_2pi,
)
from policies.planning.factor_graph import CentroidPlanner, as_obstacles, straight_reference
from policies.planning.params import FactorGraphParams
from policies.planning.protocol import Planner

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class KinematicScenario:
    """Start pose (x, y in m, θ in rad), goal position (m) and point obstacles (M, 2) (m)."""

    start: tuple[float, float, float]
    goal: tuple[float, float]
    obstacles: tuple[tuple[float, float], ...] = ()


EXP1 = KinematicScenario(
    start=EXP1_PAPER_START, goal=EXP1_PAPER_GOAL[:2], obstacles=EXP1_PAPER_OBSTACLES
)
"""The paper's Exp 1 (Table I, Fig. 4)."""
EXP2 = KinematicScenario(start=(0.0, 0.0, 0.0), goal=(5.0, 3.0))
"""The paper's Exp 2 (Table III), without obstacles."""


@dataclass(frozen=True)
class Disturbance:
    """A push of every robot by (dx, dy) (m, world frame) after the translation of ``step``."""

    step: int
    dx: float
    dy: float


@dataclass(frozen=True)
class KinematicResult:
    """One pure-simulation run.

    Attributes:
        reference_xy: Straight-line reference r (N+1, 2), m.
        u_ref_xy: Reference velocities (N, 2), m/s.
        centroid_poses: Real centroid c_0..c_N (N+1, 3), m and rad.
        robot_poses: Robot poses (N+1, I, 3), m and rad.
        plans_xy: The plan returned at each step (N, N+1, 2), m.
        controls_xy: Executed centroid velocities U[k] (N, 2), m/s.
        lm_iterations: Successful LM iterations per step (N,).
        statuses: Planner status per step.
        solve_times_s: Planner wall time per step (N,), s.
        formation_rotations: Steps at which the payload turned (|Δ_c| > threshold).
        loop_time_s: Wall time of the whole k-loop (graph build, LM, commands, motion), s.
        loop_cpu_s: Process time of the same loop, s (less affected by other jobs).
    """

    reference_xy: FloatArray
    u_ref_xy: FloatArray
    centroid_poses: FloatArray
    robot_poses: FloatArray
    plans_xy: FloatArray
    controls_xy: FloatArray
    lm_iterations: NDArray[np.int64]
    statuses: tuple[str, ...]
    solve_times_s: FloatArray
    formation_rotations: int
    loop_time_s: float
    loop_cpu_s: float = float("nan")


def simulate(
    start: ArrayLike,
    goal: ArrayLike,
    obstacles: ArrayLike | None,
    formation: ArrayLike,
    params: FactorGraphParams | None = None,
    disturbance: Disturbance | tuple[int, float, float] | None = None,
    *,
    drive: DriveParams | None = None,
    planner: Planner | None = None,
) -> KinematicResult:
    """Run the MR.CAP loop in pure kinematic simulation.

    Args:
        start: Start pose (3,) (x, y in m, θ in rad; 0 if omitted); every reference heading is θ.
        goal: Goal pose (2,) or (3,); its heading is ignored, as in the code.
        obstacles: (M, 2) points or (M, 3) discs (x, y, ρ), m; None for none.
        formation: Rows (R_i (m), ψ_i (rad)) of robot i about the centroid, (I, 2).
        params: Planner parameters (defaults: the authors' code).
        disturbance: (step, dx, dy) applied to all robots after the translation of that step.
        drive: Wheel radius, track and rotation threshold.
        planner: Any centroid planner (`policies.planning.protocol.Planner`, e.g. from
            `policies.planning.factory.make_planner`); its ``params`` give N and Ts, and
            ``params`` is not used. Default: ``CentroidPlanner(params)``.
    """
    params = params or FactorGraphParams()
    planner = CentroidPlanner(params) if planner is None else planner
    params = planner.params
    drive = drive or DriveParams()
    if disturbance is not None and not isinstance(disturbance, Disturbance):
        disturbance = Disturbance(*disturbance)
    N, T = params.N, params.Ts
    start_pose = np.zeros(3)
    start_pose[: len(start)] = np.asarray(start, dtype=float)
    start_pose[2] = wrap_2pi(start_pose[2])
    obstacle_array = as_obstacles(obstacles)
    offsets = formation_offsets(formation)
    reference, u_ref = straight_reference(start_pose[:2], np.asarray(goal)[:2], N, T)

    centroids = np.zeros((N + 1, 3))
    robots = np.zeros((N + 1, len(offsets), 3))
    centroids[0] = start_pose
    robots[0] = place_robots(start_pose, offsets)
    plans = np.zeros((N, N + 1, 2))
    controls = np.zeros((N, 2))
    iterations = np.zeros(N, dtype=np.int64)
    solve_times = np.zeros(N)
    statuses: list[str] = []
    rotations = 0
    previous_plan = reference.copy()

    loop_start, cpu_start = time.perf_counter(), time.process_time()
    for k in range(N):
        result = planner.plan(k, centroids[k, :2], previous_plan, reference, u_ref, obstacle_array)
        step = staged_step(robots[k], centroids[k], result.controls_xy[k], T, drive)
        poses = step.poses
        if disturbance is not None and disturbance.step == k:
            poses = poses + (disturbance.dx, disturbance.dy, 0.0)
        robots[k + 1] = poses
        centroids[k + 1] = centroid_from_robots(poses, offsets, fallback_heading=centroids[k, 2])
        previous_plan = result.poses_xy
        plans[k], controls[k] = result.poses_xy, result.controls_xy[k]
        iterations[k], solve_times[k] = result.iterations, result.solve_time_s
        statuses.append(result.status)
        rotations += int(step.rotated)
    loop_time, loop_cpu = time.perf_counter() - loop_start, time.process_time() - cpu_start

    return KinematicResult(
        reference_xy=reference,
        u_ref_xy=u_ref,
        centroid_poses=centroids,
        robot_poses=robots,
        plans_xy=plans,
        controls_xy=controls,
        lm_iterations=iterations,
        statuses=tuple(statuses),
        solve_times_s=solve_times,
        formation_rotations=rotations,
        loop_time_s=loop_time,
        loop_cpu_s=loop_cpu,
    )


def square_formation(count: int = 4, radius: float = 0.6) -> FloatArray:
    """The code's formation: R_i = radius (m), ψ_i = π/4 + (i mod 4)·π/2 (rad), (count, 2).

    Beyond 4 robots the code stacks robots on the same four spots (docs/design-notes.md,
    "Formations beyond four robots").
    """
    psi = np.pi / 4.0 + (np.arange(count) % 4) * np.pi / 2.0
    return np.column_stack([np.full(count, radius), psi])
