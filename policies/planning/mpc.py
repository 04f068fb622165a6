"""The paper's MPC baselines (MPC-C, MPC-P; G = AUGLAG, GF = COBYLA) as centroid planners.

:class:`MPCPlanner` has the role and the interface of
:class:`~policies.planning.factor_graph.CentroidPlanner`: ``plan(k, current_xy,
previous_plan_xy, reference_xy, u_ref_xy, obstacles)`` returns a :class:`MPCResult` (a
:class:`~policies.planning.factor_graph.PlanResult`) whose ``controls_xy[k]`` is the velocity
to execute. So the pure simulation (:func:`~policies.kinematic.pure_simulation.simulate`) and
the closed-loop expert (:class:`~policies.expert.PlannerExpert`) run it through the same
robot pipeline as the factor graph. The formulation and every choice the paper leaves open
are in :class:`~policies.planning.mpc_params.MPCParams`.

Each step solves one small NLopt problem over z = (v_k..v_{k+H-1}, p_{k+1}..p_{k+H}):

1. build the horizon problem (reference slice, obstacle pairs, the constant motion matrix);
2. initial guess: the reference velocities, states rolled out from the measured p_k;
3. optimise (AUGLAG + inner optimiser with analytic gradients, or COBYLA);
4. read out: execute v_k; the returned plan is the roll-out of the optimised velocities from
   p_k (what the robots will do), the optimiser's own states are ``states_xy``.

Solver failures are data: NLopt's own exceptions (``RoundoffLimited``, ``ForcedStop``,
``runtime_error``, all with empty messages; AUGLAG re-raises a failure of its inner optimiser
as ``runtime_error``) and non-finite results give status ``"failed"`` and the best point
evaluated so far (the reference velocities if there is none); nothing raises. Programming
errors (any other exception, including NLopt's ``invalid_argument``) do.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import nlopt
import numpy as np
from numpy.typing import ArrayLike, NDArray

from policies.planning.factor_graph import PlanResult, _checked, as_obstacles, hinge_residuals
from policies.planning.mpc_params import MPCParams

FloatArray = NDArray[np.float64]

NLOPT_FAILURES: tuple[type[BaseException], ...] = (
    nlopt.RoundoffLimited,
    nlopt.ForcedStop,
    nlopt.runtime_error,
)
"""NLopt exceptions that mean "the solver failed", not "the caller made an error"."""

_RESULT_NAMES = {
    getattr(nlopt, name): name
    for name in (
        "SUCCESS",
        "STOPVAL_REACHED",
        "FTOL_REACHED",
        "XTOL_REACHED",
        "MAXEVAL_REACHED",
        "MAXTIME_REACHED",
        "FAILURE",
        "ROUNDOFF_LIMITED",
        "FORCED_STOP",
    )
}
_NOT_CONVERGED = (nlopt.MAXEVAL_REACHED, nlopt.MAXTIME_REACHED)
_MIN_DISTANCE = 1e-12  # m; below it the clearance gradient direction is undefined


@dataclass(frozen=True)
class MPCResult(PlanResult):
    """A :class:`PlanResult` with the MPC's own read-out.

    ``poses_xy`` is the reference except p_k (the measured position) and p_{k+1..k+H}, the
    roll-out p_k + T Σ v of the optimised velocities; ``controls_xy`` is u_ref except
    v_{k..k+H-1}; ``iterations`` counts the distinct points evaluated; the errors are the
    objective f at the initial guess and at the returned point.

    Attributes:
        states_xy: The optimiser's states p_{k+1..k+H} (H, 2), m (MPC-P may leave them off
            the roll-out: its motion model is only a penalty).
        solver_info: ``solver_result`` (NLopt result name, or the exception class name),
            ``evaluations``, ``horizon``, ``constraint_violation`` (largest, m; MPC-C),
            ``motion_residual`` (largest ‖p_{n+1} - p_n - T v_n‖, m) and ``fallback``
            (``None``, ``"best_evaluated"`` or ``"reference"``).
    """

    states_xy: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    solver_info: dict[str, Any] = field(default_factory=dict)


def clearance_constraints(
    positions: FloatArray, obstacle_xy: FloatArray, radius: FloatArray, escape_dir: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """MPC-C's inequality constraints c = R_o - ‖p - o‖ ≤ 0 and their gradients, pair by pair.

    Args:
        positions: Positions of the pairs (m, 2), m.
        obstacle_xy: Obstacle centres of the pairs (m, 2), m.
        radius: Effective radius R_o of each pair (m,), m.
        escape_dir: Unit vector (2,) used as the push direction where d = 0 exactly.

    Returns:
        Values (m,), m, and gradients dc/dp (m, 2) (dimensionless).
    """
    offsets = positions - obstacle_xy
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    safe = np.maximum(distance, _MIN_DISTANCE)[:, None]
    direction = np.where(distance[:, None] > _MIN_DISTANCE, offsets / safe, escape_dir)
    return radius - distance, -direction


class _Horizon:
    """The NLopt problem of one step: objective, constraints, their gradients, and a cache.

    NLopt evaluates the objective and the constraints at the same point one after another,
    so everything is computed once per point. The best point seen is kept, since a failing
    ``optimize()`` returns none.
    """

    def __init__(
        self,
        params: MPCParams,
        current: FloatArray,
        reference: FloatArray,
        v_ref: FloatArray,
        target: FloatArray,
        obstacles: FloatArray,
        escape: FloatArray,
    ) -> None:
        p = params
        self.params, self.current, self.reference, self.v_ref = p, current, reference, v_ref
        self.target, self.escape = target, escape
        H = self.H = len(reference)
        self.A = _motion_matrix(H, p.Ts)
        self.b = np.zeros(2 * H)
        self.b[:2] = current
        # Obstacle pairs (state index in the horizon, obstacle centre, effective radius).
        radius = p.obstacle_radius + obstacles[:, 2]
        states, index = np.meshgrid(np.arange(H), np.arange(len(obstacles)), indexing="ij")
        states, index = states.ravel(), index.ravel()
        if p.obstacle_selection == "near_reference" and len(index):
            gap = np.hypot(*(reference[states] - obstacles[index, :2]).T)
            keep = gap < radius[index]
            states, index = states[keep], index[keep]
        self.pair_state = states
        self.pair_xy = obstacles[index, :2]
        self.pair_radius = radius[index]
        self.n_constraints = len(states) if p.form == "C" else 0
        # Where each pair's clearance gradient sits in the constraints' Jacobian.
        self._pair_rows, self._pair_columns = np.arange(len(states)), 2 * H + 2 * states
        self.evaluations = 0
        self._cached_z: bytes | None = None  # the bytes of the last point evaluated
        self.best_z: FloatArray | None = None
        self._best_key = (True, np.inf)

    # Read-out helpers ------------------------------------------------------------------------

    def split(self, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Velocities (H, 2) (m/s) and positions (H, 2) (m) of a decision vector."""
        H = self.H
        return z[: 2 * H].reshape(H, 2), z[2 * H :].reshape(H, 2)

    def initial_guess(self) -> FloatArray:
        """Reference velocities and the positions they reach from the current one."""
        states = self.current + self.params.Ts * np.cumsum(self.v_ref, axis=0)
        return np.concatenate([self.v_ref.ravel(), states.ravel()])

    # Evaluation ------------------------------------------------------------------------------

    def evaluate(self, z: FloatArray, gradients: bool) -> None:
        """Compute f, the constraints and (optionally) their gradients at z, unless cached."""
        key = z.tobytes()
        if key == self._cached_z and (self._has_gradients or not gradients):
            return
        p = self.params
        v, pos = self.split(z)
        motion = self.A @ z - self.b
        track = pos - self.reference
        end = pos[-1] - self.target
        control = v - self.v_ref
        f = p.w_state * (track**2).sum() + p.w_terminal * (end @ end)
        f += p.w_control * (control**2).sum()
        grad = np.concatenate([2 * p.w_control * control.ravel(), 2 * p.w_state * track.ravel()])
        grad[-2:] += 2 * p.w_terminal * end
        pair_pos = pos[self.pair_state]
        violation = 0.0
        if p.form == "P":
            f += p.w_motion * (motion @ motion)
            grad += 2 * p.w_motion * (self.A.T @ motion)
            hinge, hinge_grad = hinge_residuals(
                pair_pos, self.pair_xy, self.pair_radius, self.escape
            )
            f += p.w_obstacle * (hinge @ hinge)
            grad_pos = np.zeros((self.H, 2))
            np.add.at(grad_pos, self.pair_state, 2 * p.w_obstacle * hinge[:, None] * hinge_grad)
            grad[2 * self.H :] += grad_pos.ravel()
            self._clearance = np.zeros(0)
        else:
            clearance, clearance_grad = clearance_constraints(
                pair_pos, self.pair_xy, self.pair_radius, self.escape
            )
            self._clearance, self._clearance_grad = clearance, clearance_grad
            violation = max(np.abs(motion).max(initial=0.0), clearance.max(initial=0.0))
        self._cached_z, self._has_gradients = key, gradients
        self.f, self.grad, self.motion, self.violation = float(f), grad, motion, float(violation)
        self.evaluations += 1
        self._remember(z)

    def _remember(self, z: FloatArray) -> None:
        """Keep the best point: feasible before infeasible, then the lower f (or violation)."""
        infeasible = self.violation > self.params.error_tol
        key = (infeasible, self.violation if infeasible else self.f)
        if key < self._best_key and math.isfinite(self.f) and np.isfinite(z).all():
            self._best_key, self.best_z = key, z.copy()

    # NLopt callbacks (gradients written in place, only when asked for) -------------------------

    def objective(self, z: FloatArray, grad: FloatArray) -> float:
        self.evaluate(z, grad.size > 0)
        if grad.size > 0:
            grad[:] = self.grad
        return self.f

    def equality(self, result: FloatArray, z: FloatArray, grad: FloatArray) -> None:
        self.evaluate(z, grad.size > 0)
        result[:] = self.motion
        if grad.size > 0:
            grad[:] = self.A

    def inequality(self, result: FloatArray, z: FloatArray, grad: FloatArray) -> None:
        self.evaluate(z, grad.size > 0)
        result[:] = self._clearance
        if grad.size > 0:
            grad[:] = 0.0
            rows, columns = self._pair_rows, self._pair_columns
            grad[rows, columns] = self._clearance_grad[:, 0]
            grad[rows, columns + 1] = self._clearance_grad[:, 1]


class MPCPlanner:
    """MPC-C / MPC-P centroid planner with the interface of ``CentroidPlanner``.

    Args:
        params: The baseline; default MPC-C G with Table II's weights.

    After each :meth:`plan`, ``last_info`` holds the result's ``solver_info`` and status.
    """

    def __init__(self, params: MPCParams | None = None) -> None:
        self.params = params or MPCParams()
        self.last_info: dict[str, Any] = {}

    @property
    def label(self) -> str:
        """``"MPC-C G"`` etc."""
        return self.params.label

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
    ) -> MPCResult:
        """Solve the horizon problem at step k. Never raises on a solver failure.

        Args:
            k: Current step, 0 <= k < N.
            current_xy: Measured centroid position (2,), m.
            previous_plan_xy: Last plan (N+1, 2), m; unused (the initial guess is the
                reference, so each step is solved alone), accepted for the common
                interface.
            reference_xy: Reference positions r (N+1, 2), m; r_N is the goal.
            u_ref_xy: Reference velocities (N, 2), m/s.
            obstacles: (M, 2) points or (M, 3) discs (x, y, ρ), m; None for none.
            no_obstacle: Solve without obstacles (benchmark floor).
        """
        start = time.perf_counter()
        p, N = self.params, self.params.N
        # The MPC's guess is the reference (docs/design-notes.md, "MPC baselines are a
        # reconstruction").
        del previous_plan_xy
        reference = _checked(reference_xy, (N + 1, 2), "reference_xy")
        u_ref = _checked(u_ref_xy, (N, 2), "u_ref_xy")
        current = _checked(current_xy, (2,), "current_xy")
        if not 0 <= k < N:
            raise ValueError(f"k must be in [0, {N}), got {k}")
        # 1. The horizon problem.
        H = min(p.horizon, N - k)
        obstacle_array = np.zeros((0, 3)) if no_obstacle else as_obstacles(obstacles)
        target = reference[k + H] if p.terminal_target == "horizon_reference" else reference[N]
        problem = _Horizon(
            p,
            current,
            reference[k + 1 : k + H + 1],
            u_ref[k : k + H],
            target,
            obstacle_array,
            _escape_direction(reference),
        )
        # 2. Initial guess.
        z0 = problem.initial_guess()
        problem.evaluate(z0, p.algorithm == "G")
        initial_error = problem.f
        # 3. Optimise.
        opt = _optimizer(p, problem)
        fallback = None
        try:
            z = np.asarray(opt.optimize(z0), dtype=float)
            code = opt.last_optimize_result()
            name = _RESULT_NAMES.get(code, str(code))
        except NLOPT_FAILURES as error:
            z, code, name = None, None, type(error).__name__
        if z is None or not np.all(np.isfinite(z)):
            z, fallback = problem.best_z, "best_evaluated"
            if z is None:
                z, fallback = problem.initial_guess(), "reference"
        # 4. Read out.
        problem.evaluate(z, False)
        v, states = problem.split(z)
        poses = reference.copy()
        poses[k] = current
        poses[k + 1 : k + H + 1] = current + p.Ts * np.cumsum(v, axis=0)
        controls = u_ref.copy()
        controls[k : k + H] = v
        status = self._status(code, fallback, problem)
        info = {
            "solver_result": name,
            "evaluations": problem.evaluations,
            "horizon": H,
            "constraint_violation": problem.violation if p.form == "C" else float("nan"),
            "motion_residual": float(np.hypot(*problem.motion.reshape(-1, 2).T).max()),
            "fallback": fallback,
        }
        self.last_info = {"status": status, **info}
        return MPCResult(
            poses_xy=poses,
            controls_xy=controls,
            status=status,
            iterations=problem.evaluations,
            initial_error=initial_error,
            final_error=problem.f,
            solve_time_s=time.perf_counter() - start,
            states_xy=states.copy(),
            solver_info=info,
        )

    def _status(self, code: int | None, fallback: str | None, problem: _Horizon) -> str:
        p = self.params
        if fallback is not None:
            return "failed"
        if code == nlopt.STOPVAL_REACHED and problem.evaluations == 1:
            return "early_exit"  # f(z0) <= stopval: the initial guess is returned (MPC-P)
        if code in _NOT_CONVERGED or (p.form == "C" and problem.violation > p.error_tol):
            return "not_converged"
        return "ok"


@functools.lru_cache(maxsize=16)
def _motion_matrix(H: int, T: float) -> FloatArray:
    """A (2H, 4H) of the motion residual e = A z - b, e_n = p_{n+1} - p_n - T v_n (read-only)."""
    shift = np.eye(H) - np.eye(H, k=-1)
    A = np.hstack([-T * np.eye(2 * H), np.kron(shift, np.eye(2))])
    A.flags.writeable = False
    return A


def _optimizer(params: MPCParams, problem: _Horizon) -> nlopt.opt:
    """The configured NLopt optimiser for one horizon problem."""
    p, n = params, 4 * problem.H
    if p.algorithm == "G":
        opt = nlopt.opt(nlopt.LD_AUGLAG, n)
        local = nlopt.opt(getattr(nlopt, p.local_algorithm), n)
        _stopping(local, p)
        opt.set_local_optimizer(local)
    else:
        opt = nlopt.opt(nlopt.LN_COBYLA, n)
    _stopping(opt, p)
    opt.set_min_objective(problem.objective)
    if p.form == "C":
        opt.add_equality_mconstraint(problem.equality, np.full(2 * problem.H, p.error_tol))
        if problem.n_constraints:
            tol = np.full(problem.n_constraints, p.error_tol)
            opt.add_inequality_mconstraint(problem.inequality, tol)
    else:
        opt.set_stopval(p.error_tol)
    return opt


def _stopping(opt: nlopt.opt, params: MPCParams) -> None:
    opt.set_maxeval(params.max_evaluations)
    opt.set_ftol_rel(params.relative_tol)
    opt.set_ftol_abs(params.absolute_tol)


def _escape_direction(reference: FloatArray) -> FloatArray:
    """Left normal of the travel direction: the push direction at d = 0 exactly."""
    travel = reference[-1] - reference[0]
    norm = np.hypot(*travel)
    return np.array([-travel[1], travel[0]]) / norm if norm > 0 else np.array([0.0, 1.0])


__all__ = ["NLOPT_FAILURES", "MPCPlanner", "MPCResult", "clearance_constraints"]
