"""MR.CAP centroid planner: a shrinking-horizon factor graph solved by GTSAM's Levenberg-Marquardt.

At iteration k the graph spans the centroid positions C_{k+1..N} and world-frame velocities
U_{k..N-1} (2-vectors, m and m/s); the current position C_k is a constant. The factors, as the
code adds them:

| factor | on | residual | σ |
|---|---|---|---|
| state prior | C_j, j = k+1..N-1 | C_j - m_j (m_j: previous plan or r_j) | sigma_state |
| control prior | U_j, j = k..N-1 | U_j - u_ref,j | sigma_control |
| motion | (C_j, U_j, C_{j+1}) | C_j + T U_j - C_{j+1} (Eq. 3) | sigma_motion |
| terminal anchor | C_N | C_N - r_N | sigma_anchor |
| obstacle hinge | gated C_j (see params) | max(0, 1 - ‖C_j - o‖ / R_o) | sigma_obstacle |

Priors are ``PriorFactorVector``; the motion model is linear and exact as a
``LinearContainerFactor(JacobianFactor)`` linearised at zero, so it runs entirely in C++; each
obstacle is ONE vectorised ``CustomFactor`` over all the states it is gated on (every call
crosses into Python; docs/design-notes.md, "One obstacle factor per obstacle").
``linear_solver="BANDED_CHOLESKY"`` (`FactorGraphParams.fast`) solves the same graph with the
same LM schedule in `policies.planning.banded` instead (docs/design-notes.md, "Banded normal
equations").

The code's Pose2 formulation carries headings that no dynamics factor touches, and its
hard-coded motion Jacobians are exact only at θ = 0 (docs/design-notes.md, "Headings are inert
in the planner"). Working in world-frame vector
space drops the inert headings, so this planner is exact for ANY start heading and reproduces the
code's θ = 0 runs (LM's damping on the inert θ's has no effect: their gradient is zero).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial
from typing import Literal

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from policies.planning import banded
from policies.planning.params import FactorGraphParams
from policies.planning.protocol import PlanResult, PlanStatus

FloatArray = NDArray[np.float64]

_MIN_DISTANCE = 1e-12  # m; below it the hinge gradient direction is undefined (d = 0)


def key(variable: Literal["c", "u"], j: int) -> int:
    """GTSAM key of centroid position C_j (``"c"``) or centroid velocity U_j (``"u"``)."""
    return gtsam.symbol(variable, j)


def straight_reference(
    start_xy: ArrayLike, goal_xy: ArrayLike, N: int, Ts: float
) -> tuple[FloatArray, FloatArray]:
    """Straight-line reference and its velocities: N + 1 evenly spaced poses, u_ref = Δr / T.

    Args:
        start_xy: Start position (2,), m.
        goal_xy: Goal position (2,), m.
        N: Number of steps.
        Ts: Time step, s.

    Returns:
        ``ref_xy`` (N+1, 2), m, evenly spaced from start to goal, and ``u_ref`` (N, 2), m/s, the
        constant velocities between them. start == goal gives N+1 copies and zero velocities.
    """
    start = np.asarray(start_xy, dtype=float)[:2]
    goal = np.asarray(goal_xy, dtype=float)[:2]
    steps = np.arange(N + 1, dtype=float)[:, None] / N
    ref_xy = start + steps * (goal - start)
    return ref_xy, np.diff(ref_xy, axis=0) / Ts


def as_obstacles(obstacles: ArrayLike | None) -> FloatArray:
    """Obstacles as an (M, 3) array of (x, y, ρ): position (m) and own radius ρ (m, 0 = point)."""
    if obstacles is None:
        return np.zeros((0, 3))
    array = np.asarray(obstacles, dtype=float)
    if array.size == 0:
        return np.zeros((0, 3))
    if array.ndim != 2 or array.shape[1] not in (2, 3):
        raise ValueError(f"obstacles must have shape (M, 2) or (M, 3), got {array.shape}")
    if array.shape[1] == 2:
        array = np.column_stack([array, np.zeros(len(array))])
    return array


def hinge_residuals(
    positions: FloatArray,
    obstacle_xy: FloatArray,
    radius: float | FloatArray,
    escape_dir: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Obstacle hinge e = max(0, 1 - d/R) and its gradient for m positions.

    Args:
        positions: Centroid positions (m, 2), m.
        obstacle_xy: Obstacle centre (2,) or one per position (m, 2), m.
        radius: Effective factor radius R_o, one or one per position (m,), m.
        escape_dir: Unit vector (2,) used as the push direction where d = 0 exactly.

    Returns:
        Residuals (m,) (dimensionless) and gradients de/dp (m, 2) (1/m); both zero where d >= R.
    """
    offsets = positions - obstacle_xy
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    inside = distance < radius
    residual = np.where(inside, 1.0 - distance / radius, 0.0)
    safe = np.maximum(distance, _MIN_DISTANCE)[:, None]
    direction = np.where(distance[:, None] > _MIN_DISTANCE, offsets / safe, escape_dir)
    gradient = np.where(inside[:, None], -direction / np.asarray(radius)[..., None], 0.0)
    return residual, gradient


def obstacle_hinge_error(
    obstacle_xy: FloatArray,
    radius: float,
    escape_dir: FloatArray,
    keys: tuple[int, ...],
    this: gtsam.CustomFactor,
    values: gtsam.Values,
    jacobians: list[FloatArray] | None,
) -> FloatArray:
    """CustomFactor error of one obstacle over the m states it is gated on.

    Residual (m,), dimensionless: one hinge per state. Jacobian i is (m, 2) with only row i set;
    an error-only call (``jacobians`` None, LM's trial steps) skips the gradient.
    """
    positions = np.array([values.atVector(k) for k in keys])
    offsets = positions - obstacle_xy
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    inside = distance < radius
    residual = np.where(inside, 1.0 - distance / radius, 0.0)
    if jacobians is not None:
        # Row i of Jacobian i is the gradient of `hinge_residuals` (the same arithmetic).
        m = len(keys)
        for i in range(m):
            block = np.zeros((m, 2))
            if inside[i]:
                d = distance[i]
                direction = offsets[i] / d if d > _MIN_DISTANCE else escape_dir
                block[i] = -direction / radius
            jacobians[i] = block
    return residual


def obstacle_windows(
    k: int,
    reference_xy: FloatArray,
    previous_plan_xy: FloatArray,
    obstacles: FloatArray,
    params: FactorGraphParams,
    *,
    near_reference: NDArray[np.bool_] | None = None,
) -> list[tuple[int, FloatArray]]:
    """Which states each obstacle's factor covers at iteration k (`params.obstacle_gating`).

    Args:
        near_reference: Optional precomputed `near_reference_mask(reference_xy, obstacles,
            params)`.

    Returns:
        ``(obstacle index, state indices j)`` for every obstacle gated on at least one state.
    """
    N = params.N
    near_ref = (
        near_reference_mask(reference_xy, obstacles, params)
        if near_reference is None
        else near_reference
    )
    if params.obstacle_gating == "reference":
        # The code: tested on r_j, j = k+1..N-1, factor placed on C_{j+1}.
        j = np.arange(k + 1, N)
        active = near_ref[:, k + 1 : N]
        shift = 1
    else:
        radius = params.factor_radius + obstacles[:, 2:3]
        plan = previous_plan_xy[None, k + 1 :]
        gaps = np.hypot(plan[..., 0] - obstacles[:, :1], plan[..., 1] - obstacles[:, 1:2])
        j = np.arange(k + 1, N + 1)
        active = near_ref[:, k + 1 :] | (gaps < radius)
        shift = 0
    return [(index, j[row] + shift) for index, row in enumerate(active) if row.any()]


def near_reference_mask(
    reference_xy: FloatArray, obstacles: FloatArray, params: FactorGraphParams
) -> NDArray[np.bool_]:
    """(M, N+1) mask: reference pose r_j lies within obstacle o's factor radius R + ρ_o."""
    radius = params.factor_radius + obstacles[:, 2:3]
    ref = reference_xy[None]
    return np.hypot(ref[..., 0] - obstacles[:, :1], ref[..., 1] - obstacles[:, 1:2]) < radius


@dataclass(frozen=True)
class NoiseModels:
    """GTSAM noise models built once from :class:`FactorGraphParams` (σ's, (x, y) entries)."""

    state: gtsam.noiseModel.Base
    control: gtsam.noiseModel.Base
    motion: gtsam.noiseModel.Base
    anchor: gtsam.noiseModel.Base
    obstacle_sigma: float

    @classmethod
    def from_params(cls, params: FactorGraphParams) -> NoiseModels:
        def sigmas(values: tuple[float, ...]) -> gtsam.noiseModel.Base:
            return gtsam.noiseModel.Diagonal.Sigmas(np.asarray(values[:2], dtype=float))

        return cls(
            state=sigmas(params.sigma_state),
            control=sigmas(params.sigma_control),
            motion=sigmas(params.sigma_motion),
            anchor=sigmas(params.sigma_anchor),
            obstacle_sigma=params.sigma_obstacle,
        )


def lm_params(params: FactorGraphParams) -> gtsam.LevenbergMarquardtParams:
    """Explicit LM parameters (docs/design-notes.md, "Levenberg–Marquardt settings"); GTSAM
    itself implements the errorTol early exit."""
    lm = gtsam.LevenbergMarquardtParams()
    lm.setMaxIterations(params.max_iterations)
    lm.setRelativeErrorTol(params.relative_error_tol)
    lm.setAbsoluteErrorTol(params.absolute_error_tol)
    lm.setErrorTol(params.error_tol)
    lm.setlambdaInitial(params.lambda_initial)
    lm.setlambdaFactor(params.lambda_factor)
    lm.setlambdaUpperBound(params.lambda_upper_bound)
    lm.setlambdaLowerBound(0.0)
    lm.setUseFixedLambdaFactor(True)
    lm.setDiagonalDamping(False)
    if params.linear_solver != "BANDED_CHOLESKY":  # not a GTSAM solver (`banded`)
        lm.setLinearSolverType(params.linear_solver)
    lm.setOrderingType(params.ordering)
    lm.setVerbosityLM("SILENT")
    return lm


class CentroidPlanner:
    """MR.CAP centroid planner: rebuild the graph at every step, solve with LM.

    What does not change between the steps of an episode (keys, motion factors between free
    states, control priors, the terminal anchor, obstacle noise models, the reference gating) is
    built once and reused; the graph of each step is the same as a fresh build.
    """

    def __init__(self, params: FactorGraphParams | None = None) -> None:
        self.params = params or FactorGraphParams()
        self.noise = NoiseModels.from_params(self.params)
        self.lm_params = lm_params(self.params)
        N = self.params.N
        self._c = [key("c", j) for j in range(N + 1)]
        self._u = [key("u", j) for j in range(N + 1)]
        self._gtsam_parts: tuple[gtsam.Values, list[gtsam.LinearContainerFactor]] | None = None
        if self.params.linear_solver == "BANDED_CHOLESKY":
            banded.load()  # SciPy's import here, not in the first plan's time
        self._obstacle_noise: dict[int, gtsam.noiseModel.Base] = {}
        self._controls: tuple[FloatArray, list[gtsam.PriorFactorVector]] | None = None
        self._anchor: tuple[FloatArray, gtsam.PriorFactorVector] | None = None
        self._gating: tuple[FloatArray, FloatArray, NDArray[np.bool_], FloatArray] | None = None

    def _linear_parts(self) -> tuple[gtsam.Values, list[gtsam.LinearContainerFactor]]:
        """The linearisation point (zeros) and the motion factors between free states, built
        once (not needed by the banded solver)."""
        if self._gtsam_parts is None:
            N, T, eye = self.params.N, self.params.Ts, np.eye(2)
            # Linearisation point of the linear factors: local coordinates are plain values.
            zeros = gtsam.Values()
            for j in range(N + 1):
                zeros.insert(self._c[j], np.zeros(2))
                zeros.insert(self._u[j], np.zeros(2))
            # Motion factors between two free states never change (index j).
            motion = [
                gtsam.LinearContainerFactor(
                    gtsam.JacobianFactor(
                        self._c[j], eye, self._u[j], T * eye, self._c[j + 1], -eye,
                        np.zeros(2), self.noise.motion,
                    ),
                    zeros,
                )
                for j in range(N)
            ]  # fmt: skip
            self._gtsam_parts = (zeros, motion)
        return self._gtsam_parts

    def _control_priors(self, u_ref_xy: FloatArray) -> list[gtsam.PriorFactorVector]:
        if self._controls is None or not np.array_equal(self._controls[0], u_ref_xy):
            factors = [
                gtsam.PriorFactorVector(self._u[j], u_ref_xy[j], self.noise.control)
                for j in range(self.params.N)
            ]
            self._controls = (u_ref_xy.copy(), factors)
        return self._controls[1]

    def _anchor_prior(self, goal_xy: FloatArray) -> gtsam.PriorFactorVector:
        if self._anchor is None or not np.array_equal(self._anchor[0], goal_xy):
            factor = gtsam.PriorFactorVector(self._c[self.params.N], goal_xy, self.noise.anchor)
            self._anchor = (goal_xy.copy(), factor)
        return self._anchor[1]

    def build_graph(
        self,
        k: int,
        current_xy: ArrayLike,
        previous_plan_xy: FloatArray,
        reference_xy: FloatArray,
        u_ref_xy: FloatArray,
        obstacles: ArrayLike | None = None,
        *,
        no_obstacle: bool = False,
    ) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
        """Factors and initial values of iteration k (arguments as in :meth:`plan`)."""
        p, noise, N, T = self.params, self.noise, self.params.N, self.params.Ts
        c_keys, u_keys = self._c, self._u
        zeros, motion = self._linear_parts()
        current = np.asarray(current_xy, dtype=float)[:2]
        previous_plan_xy = np.asarray(previous_plan_xy, dtype=float)
        reference_xy = np.asarray(reference_xy, dtype=float)
        u_ref_xy = np.asarray(u_ref_xy, dtype=float)
        graph = gtsam.NonlinearFactorGraph()

        # 1a. State priors on C_{k+1..N-1}: the previous plan gives the path a memory.
        means = previous_plan_xy if p.obstacle_avoidance else reference_xy
        for j in range(k + 1, N):
            graph.add(gtsam.PriorFactorVector(c_keys[j], means[j], noise.state))
        # 1b. Control priors on U_{k..N-1}: a weak pull toward the reference velocity.
        controls = self._control_priors(u_ref_xy)
        for j in range(k, N):
            graph.add(controls[j])
        # 1c. Motion model C_j + T U_j - C_{j+1} = 0 (Eq. 3); C_k is a constant, moved into b.
        eye = np.eye(2)
        jf = gtsam.JacobianFactor(u_keys[k], T * eye, c_keys[k + 1], -eye, -current, noise.motion)
        graph.add(gtsam.LinearContainerFactor(jf, zeros))
        for j in range(k + 1, N):
            graph.add(motion[j])
        # 1d. Terminal anchor of C_N at the goal r_N.
        graph.add(self._anchor_prior(reference_xy[N]))
        # 1e. One vectorised hinge factor per obstacle over the states it is gated on.
        if p.obstacle_avoidance and not no_obstacle:
            self._add_obstacles(graph, k, previous_plan_xy, reference_xy, as_obstacles(obstacles))

        # 2. Initial values: C from the previous plan, U from u_ref (not warm-started, as in the
        # code; docs/design-notes.md, "Previous plan as prior, reference as initial controls").
        initial = gtsam.Values()
        for j in range(k + 1, N + 1):
            initial.insert(c_keys[j], previous_plan_xy[j])
        for j in range(k, N):
            initial.insert(u_keys[j], u_ref_xy[j])
        return graph, initial

    def _reference_gating(
        self, reference_xy: FloatArray, obstacles: FloatArray
    ) -> tuple[NDArray[np.bool_], FloatArray]:
        """Near-reference mask and escape direction, cached while reference and obstacles stay."""
        cached = self._gating
        if (
            cached is None
            or not np.array_equal(cached[0], reference_xy)
            or not np.array_equal(cached[1], obstacles)
        ):
            travel = reference_xy[-1] - reference_xy[0]
            norm = np.hypot(*travel)
            # Push direction at d = 0 exactly: the left normal of the travel direction.
            escape = np.array([-travel[1], travel[0]]) / norm if norm > 0 else np.array([0.0, 1.0])
            mask = near_reference_mask(reference_xy, obstacles, self.params)
            cached = self._gating = (reference_xy.copy(), obstacles.copy(), mask, escape)
        return cached[2], cached[3]

    def _add_obstacles(
        self,
        graph: gtsam.NonlinearFactorGraph,
        k: int,
        previous_plan_xy: FloatArray,
        reference_xy: FloatArray,
        obstacles: FloatArray,
    ) -> None:
        if len(obstacles) == 0:
            return
        near_ref, escape = self._reference_gating(reference_xy, obstacles)
        windows = obstacle_windows(
            k, reference_xy, previous_plan_xy, obstacles, self.params, near_reference=near_ref
        )
        for index, states in windows:
            keys = tuple(self._c[j] for j in states)
            radius = self.params.factor_radius + obstacles[index, 2]
            error = partial(obstacle_hinge_error, obstacles[index, :2].copy(), radius, escape, keys)
            graph.add(gtsam.CustomFactor(self._noise_of(len(keys)), gtsam.KeyVector(keys), error))

    def _noise_of(self, rows: int) -> gtsam.noiseModel.Base:
        noise = self._obstacle_noise.get(rows)
        if noise is None:
            noise = gtsam.noiseModel.Isotropic.Sigma(rows, self.noise.obstacle_sigma)
            self._obstacle_noise[rows] = noise
        return noise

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
    ) -> PlanResult:
        """Replan from step k to the terminal N. Never raises on a solver failure.

        Args:
            k: Current step, 0 <= k < N.
            current_xy: Measured centroid position (2,), m.
            previous_plan_xy: Last plan P (N+1, 2), m (the reference at k = 0).
            reference_xy: Reference positions r (N+1, 2), m; r_N is the goal.
            u_ref_xy: Reference velocities (N, 2), m/s.
            obstacles: (M, 2) points or (M, 3) discs (x, y, ρ), m; None for none.
            no_obstacle: Build the same graph without obstacle factors (benchmark floor).
        """
        start = time.perf_counter()
        N = self.params.N
        plan_prev = _checked(previous_plan_xy, (N + 1, 2), "previous_plan_xy")
        reference = _checked(reference_xy, (N + 1, 2), "reference_xy")
        u_ref = _checked(u_ref_xy, (N, 2), "u_ref_xy")
        current = _checked(current_xy, (2,), "current_xy")
        if not 0 <= k < N:
            raise ValueError(f"k must be in [0, {N}), got {k}")
        if self.params.linear_solver == "BANDED_CHOLESKY":
            return self._plan_banded(k, current, plan_prev, reference, u_ref, obstacles,
                                     no_obstacle, start)  # fmt: skip
        try:
            # 1-2. Factors and initial values.
            graph, initial = self.build_graph(
                k, current, plan_prev, reference, u_ref, obstacles, no_obstacle=no_obstacle
            )
            # 3. Optimise.
            optimizer = gtsam.LevenbergMarquardtOptimizer(graph, initial, self.lm_params)
            initial_error = optimizer.error()
            result = optimizer.optimize()
            final_error = optimizer.error()
            # 4. Read out.
            poses = reference.copy()
            poses[k] = current
            poses[k + 1 :] = gtsam.utilities.extractVectors(result, "c")
            controls = u_ref.copy()
            controls[k:] = gtsam.utilities.extractVectors(result, "u")
        except RuntimeError:  # GTSAM's C++ exceptions, e.g. IndeterminantLinearSystemException
            return self._failed(plan_prev, u_ref, start)
        if not (np.isfinite(poses).all() and np.isfinite(controls).all()):
            return self._failed(plan_prev, u_ref, start)
        status = self._status(optimizer.iterations(), initial_error, optimizer.lambda_())
        return PlanResult(
            poses_xy=poses,
            controls_xy=controls,
            status=status,
            iterations=optimizer.iterations(),
            initial_error=initial_error,
            final_error=final_error,
            solve_time_s=time.perf_counter() - start,
        )

    def _plan_banded(
        self,
        k: int,
        current: FloatArray,
        plan_prev: FloatArray,
        reference: FloatArray,
        u_ref: FloatArray,
        obstacles: ArrayLike | None,
        no_obstacle: bool,
        start: float,
    ) -> PlanResult:
        """`plan` with ``linear_solver="BANDED_CHOLESKY"``: the same graph in `banded`."""
        p = self.params
        means = plan_prev if p.obstacle_avoidance else reference
        windows: list[tuple[int, NDArray[np.int64]]] = []
        escape = np.array([0.0, 1.0])
        obstacle_array = as_obstacles(obstacles)
        if p.obstacle_avoidance and not no_obstacle and len(obstacle_array):
            near_ref, escape = self._reference_gating(reference, obstacle_array)
            windows = obstacle_windows(
                k, reference, plan_prev, obstacle_array, p, near_reference=near_ref
            )
        pairs = banded.pairs_from_windows(windows, obstacle_array, p.factor_radius, k)
        solution = banded.solve(p, k, current, means, plan_prev, reference, u_ref, pairs, escape)
        poses = reference.copy()
        poses[k] = current
        poses[k + 1 :] = solution.c_xy
        controls = u_ref.copy()
        controls[k:] = solution.u_xy
        if not (np.isfinite(poses).all() and np.isfinite(controls).all()):
            return self._failed(plan_prev, u_ref, start)
        return PlanResult(
            poses_xy=poses,
            controls_xy=controls,
            status=self._status(solution.iterations, solution.initial_error, solution.lam),
            iterations=solution.iterations,
            initial_error=solution.initial_error,
            final_error=solution.final_error,
            solve_time_s=time.perf_counter() - start,
        )

    def _status(self, iterations: int, initial_error: float, lam: float) -> PlanStatus:
        p = self.params
        if initial_error <= p.error_tol:
            return "early_exit"
        if iterations >= p.max_iterations or lam >= p.lambda_upper_bound:
            return "not_converged"
        return "ok"

    @staticmethod
    def _failed(previous_plan: FloatArray, u_ref: FloatArray, start: float) -> PlanResult:
        return PlanResult(
            poses_xy=previous_plan.copy(),
            controls_xy=u_ref.copy(),
            status="failed",
            iterations=0,
            initial_error=float("nan"),
            final_error=float("nan"),
            solve_time_s=time.perf_counter() - start,
        )


def _checked(array: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    value = np.asarray(array, dtype=float)
    if shape == (2,) and value.shape == (3,):
        value = value[:2]
    if value.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
    return value
