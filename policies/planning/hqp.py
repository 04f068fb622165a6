"""The HQP baseline: a stack of prioritised tasks solved as a cascade of QPs (`qpsolvers`).

:class:`HQPPlanner` has the role and the interface of the factor graph's `CentroidPlanner`:
``plan(k, current_xy, previous_plan_xy, reference_xy, u_ref_xy, obstacles)`` returns a
:class:`HQPResult` whose ``controls_xy[k]`` is the centroid velocity to execute for Ts, so the
pure simulation and the closed-loop expert drive it through the same robot pipeline.

Each level l solves min ½‖w_l‖² + ½ε‖v‖² over the velocity v and the level's slacks w_l,
subject to its own rows (A v - w = b, or A v - w <= b) and to every level above kept at its
optimum (their rows with their optimal slacks fixed); the next level inherits them. A level
without rows (nothing in sight) is skipped.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import qpsolvers
from numpy.typing import ArrayLike, NDArray

from policies.planning.factor_graph import _checked, as_obstacles
from policies.planning.hqp_params import HQPParams
from policies.planning.protocol import PlanResult, PlanStatus

FloatArray = NDArray[np.float64]

_FIX_TOL = 1e-9
"""Slack added when a level's optimum is fixed for the levels below, against round-off (m/s)."""
_MIN_DISTANCE = 1e-12
"""Below this centre distance the avoidance direction is undefined (m)."""


@dataclass(frozen=True)
class Task:
    """One level of the stack: ``A v = b`` (equality) or ``A v <= b`` rows, with a name."""

    name: str
    A: FloatArray
    b: FloatArray
    equality: bool


@dataclass(frozen=True)
class HQPResult(PlanResult):
    """A :class:`PlanResult` with the stack's read-out.

    ``poses_xy`` is the reference below k, the measured position at k, p_k + Ts v at k + 1, then
    a straight run to the goal; ``iterations`` counts the QPs solved; the errors are the
    stack's summed squared task errors at the goal velocity and at the returned one.

    Attributes:
        solver_info: ``levels`` (per level: ``name``, ``rows``, ``residual`` = ‖w‖ in m/s,
            ``status``), ``visible_obstacles``, ``desired_velocity`` (m/s) and ``fallback``
            (``None``, or the level whose QP failed: the levels above it are kept).
    """

    solver_info: dict[str, Any] = field(default_factory=dict)


class HQPPlanner:
    """Hierarchical QP centroid planner after Koung et al. (RA-L 2021), on this team.

    The paper fixes the stack's order (formation and limits, then avoidance, then the task) and
    that avoidance sees only the sensor's current view; what it does not fix, and why:

    - **Decision variable.** The centroid velocity v (m/s), held for one step Ts, as every
      planner here returns: the robots' commands follow from it through the shared pipeline.
    - **Level 1, rigid formation and wheel limits.** The payload is pinned on the robots and
      keeps its heading, so the formation is rigid when the team translates: every robot's
      rim moves at v, and each wheel limit is ‖v‖ <= `max_speed`, written as the
      `speed_sides` half-planes of the inscribed regular polygon (linear rows, never above the
      limit).
    - **Level 2, avoidance from a local view.** Only obstacles whose edge is within
      `sensing_range` of the centroid (3.5 m, a TurtleBot3's LDS-01 lidar range) give rows;
      no map. Each is a velocity damper n·v >= -ξ (d - R_o) / Ts with n the unit direction from
      the obstacle, d the centre distance and R_o = system radius + `margin` + ρ_o: the
      collision radius, not the factor graph's R = system + safety radius, which is a soft
      hinge there; as a hard row it would close gaps the factor graph threads (Exp 1 passes
      0.503 m from a point obstacle). The distance
      to a disc is convex, so its linearisation is a lower bound: a step that satisfies the row
      stays at least R_o away over its whole segment (or, inside R_o, moves out). Inequality
      rows with slack, so an infeasible view degrades rather than fails.
    - **Level 3, goal tracking.** v = (r_N - p_k) / ((N - k) Ts): the straight run from where
      the team is to the goal, due at step N like the reference (``goal_tracking="goal"``);
      following the reference's next pose instead is an option. A reference seeded from a
      map (the expert's corridor) would give HQP a full-map plan, which [5] does not have.
    - **Solver.** `qpsolvers` with quadprog (dense Goldfarb-Idnani, exact on these tiny QPs);
      clarabel is the option. A ½ε‖v‖² term makes each QP strictly convex.
    - **Failures.** A QP that fails or returns non-finite values keeps the solution of the
      levels above it (zero velocity if level 1 fails): status ``"failed"``, recorded in
      ``solver_info["fallback"]``, never an exception.

    Args:
        params: The stack's constants; default `HQPParams()`.
    """

    label = "HQP"

    def __init__(self, params: HQPParams | None = None) -> None:
        self.params = params or HQPParams()
        self.last_info: dict[str, Any] = {}

    def tasks(
        self, current: FloatArray, desired: FloatArray, obstacles: FloatArray
    ) -> tuple[list[Task], int]:
        """The stack at a centroid position: its levels and the number of obstacles seen."""
        p = self.params
        angles = 2 * np.pi * np.arange(p.speed_sides) / p.speed_sides
        sides = np.column_stack([np.cos(angles), np.sin(angles)])
        inscribed = p.max_speed * np.cos(np.pi / p.speed_sides)
        levels = [Task("formation and wheel limits", sides, np.full(len(sides), inscribed), False)]
        offsets = current - obstacles[:, :2]
        distance = np.hypot(offsets[:, 0], offsets[:, 1])
        seen = distance - obstacles[:, 2] <= p.sensing_range
        offsets, distance, radius = offsets[seen], distance[seen], obstacles[seen, 2]
        if len(distance):
            safe = np.maximum(distance, _MIN_DISTANCE)[:, None]
            normal = np.where(distance[:, None] > _MIN_DISTANCE, offsets / safe, [1.0, 0.0])
            gap = distance - (p.keep_out + radius)
            levels.append(Task("obstacle avoidance", -normal, p.damper_gain * gap / p.Ts, False))
        levels.append(Task("goal tracking", np.eye(2), desired, True))
        return levels, int(seen.sum())

    def plan(
        self,
        k: int,
        current_xy: ArrayLike,
        previous_plan_xy: ArrayLike,
        reference_xy: ArrayLike,
        u_ref_xy: ArrayLike,
        obstacles: ArrayLike | None = None,
        *,
        no_obstacle: bool = False,
    ) -> HQPResult:
        """Solve the stack at step k. Never raises on a solver failure.

        Args:
            k: Current step, 0 <= k < N.
            current_xy: Measured centroid position (2,), m.
            previous_plan_xy: Last plan (N+1, 2), m; unused (the stack is reactive).
            reference_xy: Reference positions r (N+1, 2), m; r_N is the goal.
            u_ref_xy: Reference velocities (N, 2), m/s.
            obstacles: (M, 2) points or (M, 3) discs (x, y, ρ), m; None for none.
            no_obstacle: Solve without obstacles (benchmark floor).
        """
        start = time.perf_counter()
        p, N = self.params, self.params.N
        del previous_plan_xy
        reference = _checked(reference_xy, (N + 1, 2), "reference_xy")
        u_ref = _checked(u_ref_xy, (N, 2), "u_ref_xy")
        current = _checked(current_xy, (2,), "current_xy")
        if not 0 <= k < N:
            raise ValueError(f"k must be in [0, {N}), got {k}")
        obstacle_array = np.zeros((0, 3)) if no_obstacle else as_obstacles(obstacles)
        if p.goal_tracking == "goal":
            desired = (reference[N] - current) / ((N - k) * p.Ts)
        else:
            desired = (reference[k + 1] - current) / p.Ts
        levels, seen = self.tasks(current, desired, obstacle_array)
        velocity, reports, fallback = self._cascade(levels)
        poses = reference.copy()
        poses[k] = current
        poses[k + 1] = current + p.Ts * velocity
        steps = np.arange(1, N - k, dtype=float)[:, None] / max(N - k - 1, 1)
        poses[k + 2 :] = poses[k + 1] + steps * (reference[N] - poses[k + 1])
        controls = u_ref.copy()
        controls[k:] = np.diff(poses[k:], axis=0) / p.Ts
        status: PlanStatus = "failed" if fallback is not None else "ok"
        info = {
            "levels": reports,
            "visible_obstacles": seen,
            "desired_velocity": desired.tolist(),
            "fallback": fallback,
        }
        self.last_info = {"status": status, **info}
        return HQPResult(
            poses_xy=poses,
            controls_xy=controls,
            status=status,
            iterations=sum(r["status"] == "solved" for r in reports),
            initial_error=_stack_error(levels, desired),
            final_error=_stack_error(levels, velocity),
            solve_time_s=time.perf_counter() - start,
            solver_info=info,
        )

    def _cascade(self, levels: list[Task]) -> tuple[FloatArray, list[dict[str, Any]], str | None]:
        """Solve the levels in order; (velocity, one report per level, failed level or None)."""
        p = self.params
        velocity = np.zeros(2)
        fixed_in: list[tuple[FloatArray, FloatArray]] = []
        fixed_eq: list[tuple[FloatArray, FloatArray]] = []
        reports: list[dict[str, Any]] = []
        fallback = None
        for task in levels:
            if fallback is not None:
                reports.append({"name": task.name, "rows": len(task.b), "status": "skipped"})
                continue
            solution = _solve_level(task, fixed_in, fixed_eq, p.regularization, p.solver)
            if solution is None:
                fallback = task.name
                reports.append({"name": task.name, "rows": len(task.b), "status": "failed"})
                continue
            velocity = solution
            residual = task.A @ velocity - task.b
            if task.equality:
                fixed_eq.append((task.A, task.A @ velocity))
            else:
                residual = np.maximum(residual, 0.0)
                fixed_in.append((task.A, task.b + residual + _FIX_TOL))
            reports.append(
                {
                    "name": task.name,
                    "rows": len(task.b),
                    "residual": float(np.linalg.norm(residual)),
                    "status": "solved",
                }
            )
        return velocity, reports, fallback


def _solve_level(
    task: Task,
    fixed_in: list[tuple[FloatArray, FloatArray]],
    fixed_eq: list[tuple[FloatArray, FloatArray]],
    regularization: float,
    solver: str,
) -> FloatArray | None:
    """One level's QP over z = (v, w); its velocity, or None if the solver failed."""
    m = len(task.b)
    n = 2 + m
    P = np.diag(np.concatenate([np.full(2, regularization), np.ones(m)]))
    q = np.zeros(n)
    own = np.hstack([task.A, -np.eye(m)])
    G_rows = [np.hstack([A, np.zeros((len(A), m))]) for A, _ in fixed_in]
    h_rows = [b for _, b in fixed_in]
    A_rows = [np.hstack([A, np.zeros((len(A), m))]) for A, _ in fixed_eq]
    b_rows = [b for _, b in fixed_eq]
    if task.equality:
        A_rows.append(own)
        b_rows.append(task.b)
    else:
        G_rows.append(own)
        h_rows.append(task.b)
    G = np.vstack(G_rows) if G_rows else None
    h = np.concatenate(h_rows) if h_rows else None
    A = np.vstack(A_rows) if A_rows else None
    b = np.concatenate(b_rows) if b_rows else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            z = qpsolvers.solve_qp(P, q, G, h, A, b, solver=solver)
    except (ValueError, ArithmeticError, qpsolvers.SolverError):
        return None
    if z is None or not np.all(np.isfinite(z)):
        return None
    return np.asarray(z[:2], dtype=float)


def _stack_error(levels: list[Task], velocity: FloatArray) -> float:
    """Summed squared task errors of the whole stack at a velocity ((m/s)^2)."""
    total = 0.0
    for task in levels:
        residual = task.A @ velocity - task.b
        if not task.equality:
            residual = np.maximum(residual, 0.0)
        total += float(residual @ residual)
    return total


__all__ = ["HQPPlanner", "HQPResult", "Task"]
