"""The factor graph of `factor_graph.CentroidPlanner` solved on its banded normal equations.

``FactorGraphParams(linear_solver="BANDED_CHOLESKY")``. Same factors, same σ's, same
Levenberg–Marquardt schedule as GTSAM's optimizer (λ trials, model fidelity, the
relative-cost stop of the λ search, `gtsam.checkConvergence`), but the residuals, their
Jacobians and the damped normal equations are built with NumPy and solved by LAPACK's banded
Cholesky (``dpbsv``, through SciPy), with no Python callback and no graph object.

Why it is banded: with the variables in chain order U_k, C_{k+1}, U_{k+1}, ..., C_N (x and y
each), a motion factor touches C_j, U_j and C_{j+1} (at most 4 scalars apart), every prior one
variable, and every obstacle hinge one state (its rows are independent per state, however many
states an obstacle's factor spans). So JᵀJ + λI has upper bandwidth 4 for any N, any obstacle
layout and any gating. The iterates equal GTSAM's up to rounding (docs/design-notes.md,
"Banded normal equations").
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import NDArray

from policies.planning.params import FactorGraphParams

FloatArray = NDArray[np.float64]

_MIN_DISTANCE = 1e-12  # m; as `factor_graph._MIN_DISTANCE`
_BAND = 4  # upper bandwidth of the normal matrix in chain order
_MIN_MODEL_FIDELITY = 1e-3  # GTSAM's LevenbergMarquardtParams default
_EPS = float(np.finfo(float).eps)


@functools.cache
def _pbsv() -> Callable[..., tuple[FloatArray, FloatArray, int]]:
    """LAPACK's dpbsv (banded symmetric positive definite solve) through SciPy."""
    from scipy.linalg import lapack

    return lapack.dpbsv


def load() -> None:
    """Import the LAPACK routine now, so that its import time is not a first plan's."""
    _pbsv()


def _solve_banded(band: FloatArray, rhs: FloatArray) -> FloatArray | None:
    """x with A x = rhs, A symmetric positive definite in upper band storage; None if not PD."""
    _, x, info = _pbsv()(band, rhs, lower=0, overwrite_ab=1, overwrite_b=1)
    return x if info == 0 else None


@functools.cache
def _linear_band(n: int, T: float, weights: tuple[tuple[float, float], ...]) -> FloatArray:
    """Upper band (5, 4n) of JᵀJ of the priors and the motion model (constant in C, U)."""
    w_state, w_control, w_motion, w_anchor = (np.asarray(w) for w in weights)
    ws2, wc2, wm2, wa2 = w_state**2, w_control**2, w_motion**2, w_anchor**2
    iu, ic = _chain_index(n)
    band = np.zeros((_BAND + 1, 4 * n))
    diag_c = np.zeros((n, 2))
    diag_c[:-1] += ws2 + wm2  # state prior; C_j as the start of motion j
    diag_c[-1] += wa2
    diag_c += wm2  # C_{j+1} as the end of motion j
    band[_BAND, iu] = wc2 + wm2 * T * T
    band[_BAND, ic] = diag_c
    band[_BAND - 2, iu[1:]] = wm2 * T  # (C_j, U_j)
    band[_BAND - 2, ic] = -wm2 * T  # (U_j, C_{j+1})
    band[_BAND - 4, ic[1:]] = -wm2  # (C_j, C_{j+1})
    band.setflags(write=False)
    return band


@functools.cache
def _weights(params: FactorGraphParams) -> tuple[tuple[float, float], ...]:
    """1/σ (x, y) of the state prior, control prior, motion model and terminal anchor."""
    sigmas = (params.sigma_state, params.sigma_control, params.sigma_motion, params.sigma_anchor)
    return tuple((1.0 / float(s[0]), 1.0 / float(s[1])) for s in sigmas)


@functools.cache
def _chain_index(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Scalar indices (n, 2) of U_{k+i} and C_{k+1+i} in chain order."""
    base = 4 * np.arange(n)[:, None] + np.arange(2)
    return base, base + 2


Pairs = tuple[NDArray[np.intp], FloatArray, FloatArray]
"""Gated (obstacle, state) pairs: state index into C_{k+1..N} (P,), centre (P, 2), radius (P,)."""


def pairs_from_windows(
    windows: list[tuple[int, NDArray[np.int64]]],
    obstacles: FloatArray,
    factor_radius: float,
    k: int,
) -> Pairs:
    """The pairs of `factor_graph.obstacle_windows` at step k, in the per-obstacle order.

    Args:
        windows: ``(obstacle index, state indices j)`` per gated obstacle.
        obstacles: Obstacles (M, 3) (x, y, ρ), m.
        factor_radius: R of a point obstacle, m (R + ρ for a disc).
        k: Current step.
    """
    if not windows:
        return np.zeros(0, dtype=np.intp), np.zeros((0, 2)), np.zeros(0)
    index = np.concatenate([np.full(len(states), i) for i, states in windows])
    states = np.concatenate([states for _, states in windows]) - (k + 1)
    return states.astype(np.intp), obstacles[index, :2], factor_radius + obstacles[index, 2]


@dataclass
class BandedSolution:
    """Result of :func:`solve`: the optimised variables and GTSAM's optimizer read-outs."""

    c_xy: FloatArray
    """C_{k+1..N} (N-k, 2), m."""
    u_xy: FloatArray
    """U_{k..N-1} (N-k, 2), m/s."""
    iterations: int
    """Successful LM iterations."""
    initial_error: float
    final_error: float
    lam: float
    """λ at the end."""


class _Problem:
    """Residuals, error, gradient and normal matrix of the step-k graph (chain order)."""

    def __init__(
        self,
        params: FactorGraphParams,
        k: int,
        current: FloatArray,
        means: FloatArray,
        reference: FloatArray,
        u_ref: FloatArray,
        pairs: Pairs,
        escape: FloatArray,
    ) -> None:
        N, T = params.N, params.Ts
        self.n = N - k
        self.T = T
        self.current = current
        self.means = means[k + 1 : N]
        self.goal = reference[N]
        self.u_ref = u_ref[k:N]
        weights = _weights(params)
        self.w_state, self.w_control, self.w_motion, self.w_anchor = map(np.asarray, weights)
        self.w_obstacle = 1.0 / params.sigma_obstacle
        self.pair_state, self.pair_xy, self.pair_radius = pairs
        self.escape = escape
        self.linear_band = _linear_band(self.n, T, weights)
        self.iu, self.ic = _chain_index(self.n)
        self.previous = np.empty((self.n, 2))
        self.previous[0] = current

    # ----------------------------------------------------------------- residuals
    def residuals(self, c: FloatArray, u: FloatArray) -> tuple[FloatArray, ...]:
        """Whitened residuals (state, control, motion, anchor, hinge) at (C, U)."""
        previous = self.previous.copy()
        previous[1:] = c[:-1]
        return (
            (c[:-1] - self.means) * self.w_state,
            (u - self.u_ref) * self.w_control,
            (previous + self.T * u - c) * self.w_motion,
            (c[-1] - self.goal) * self.w_anchor,
            self.w_obstacle * self.hinge(c)[0],
        )

    def hinge(self, c: FloatArray, gradient: bool = False) -> tuple[FloatArray, FloatArray | None]:
        """Hinge e = max(0, 1 - d/R) per (obstacle, state) pair, and de/dC if asked."""
        if self.pair_state.size == 0:
            return np.zeros(0), np.zeros((0, 2)) if gradient else None
        offsets = c[self.pair_state] - self.pair_xy
        distance = np.hypot(offsets[:, 0], offsets[:, 1])
        inside = distance < self.pair_radius
        residual = np.where(inside, 1.0 - distance / self.pair_radius, 0.0)
        if not gradient:
            return residual, None
        safe = np.maximum(distance, _MIN_DISTANCE)[:, None]
        direction = np.where(distance[:, None] > _MIN_DISTANCE, offsets / safe, self.escape)
        return residual, np.where(inside[:, None], -direction / self.pair_radius[:, None], 0.0)

    @staticmethod
    def error(residuals: tuple[FloatArray, ...]) -> float:
        """GTSAM's error ½ Σ ‖whitened residual‖²."""
        return 0.5 * sum(float(np.vdot(r, r)) for r in residuals)

    # ------------------------------------------------------------- normal system
    def gradient_and_band(
        self, c: FloatArray, residuals: tuple[FloatArray, ...]
    ) -> tuple[FloatArray, FloatArray]:
        """Jᵀr (4n,) and the band of JᵀJ (5, 4n) at C."""
        r_state, r_control, r_motion, r_anchor, _ = residuals
        T, w_m = self.T, self.w_motion
        iu, ic = self.iu, self.ic
        g_u = r_control * self.w_control + T * w_m * r_motion
        g_c = -w_m * r_motion
        g_c[:-1] += r_state * self.w_state + w_m * r_motion[1:]
        g_c[-1] += r_anchor * self.w_anchor
        band = self.linear_band.copy()
        residual, de_dc = self.hinge(c, gradient=True)
        jac = self.w_obstacle * de_dc
        if residual.size:
            rows = self.w_obstacle * residual
            np.add.at(g_c, self.pair_state, rows[:, None] * jac)
            xx = np.bincount(self.pair_state, jac[:, 0] * jac[:, 0], self.n)
            yy = np.bincount(self.pair_state, jac[:, 1] * jac[:, 1], self.n)
            xy = np.bincount(self.pair_state, jac[:, 0] * jac[:, 1], self.n)
            band[_BAND, ic[:, 0]] += xx
            band[_BAND, ic[:, 1]] += yy
            band[_BAND - 1, ic[:, 1]] += xy
        gradient = np.empty(4 * self.n)
        gradient[iu] = g_u
        gradient[ic] = g_c
        return gradient, band

    def split(self, delta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(δC, δU) from a chain-ordered vector."""
        blocks = delta.reshape(self.n, 2, 2)
        return blocks[:, 1], blocks[:, 0]


def solve(
    params: FactorGraphParams,
    k: int,
    current: FloatArray,
    means: FloatArray,
    initial_c: FloatArray,
    reference: FloatArray,
    u_ref: FloatArray,
    pairs: Pairs,
    escape: FloatArray,
) -> BandedSolution:
    """Levenberg–Marquardt on the step-k graph, GTSAM's schedule, banded normal equations.

    Args:
        params: Planner parameters (σ's, tolerances, λ schedule).
        k: Current step.
        current: Measured centroid C_k (2,), m.
        means: State-prior means (N+1, 2), m.
        initial_c: Initial C (N+1, 2), m (rows k+1..N are used); U starts at u_ref.
        reference: Reference (N+1, 2), m; r_N anchors C_N.
        u_ref: Reference velocities (N, 2), m/s.
        pairs: Gated (obstacle, state) pairs (`pairs_from_windows`).
        escape: Push direction where d = 0 exactly (2,).

    A damped system that is not positive definite counts as a failed λ trial, as GTSAM's
    indeterminate-system exception does.
    """
    problem = _Problem(params, k, current, means, reference, u_ref, pairs, escape)
    p = params
    c = np.array(initial_c[k + 1 :], dtype=float)
    u = np.array(u_ref[k:], dtype=float)
    residuals = problem.residuals(c, u)
    error = initial_error = problem.error(residuals)
    lam, iterations = p.lambda_initial, 0
    if error <= p.error_tol:
        return BandedSolution(c, u, 0, initial_error, error, lam)
    while True:
        previous_error = error
        # One outer iteration: linearise, then try λ until a step succeeds or the search stops.
        gradient, band = problem.gradient_and_band(c, residuals)
        while True:
            damped = band.copy()
            damped[_BAND] += lam
            delta = _solve_banded(damped, -gradient)
            success = stop = False
            if delta is not None and np.isfinite(delta).all():
                # Decrease of the undamped linear model ½‖r + Jδ‖², from (JᵀJ + λI) δ = -Jᵀr.
                linear_change = 0.5 * (lam * float(delta @ delta) - float(gradient @ delta))
                if linear_change >= 0:
                    dc, du = problem.split(delta)
                    new_c, new_u = c + dc, u + du
                    new_residuals = problem.residuals(new_c, new_u)
                    new_error = problem.error(new_residuals)
                    change = error - new_error
                    if linear_change > _EPS * error:
                        success = change / linear_change > _MIN_MODEL_FIDELITY
                    stop = abs(change) < p.relative_error_tol * error
            if success:
                c, u, residuals, error = new_c, new_u, new_residuals, new_error
                lam = max(0.0, lam / p.lambda_factor)
                iterations += 1
                break
            if stop:
                break
            lam *= p.lambda_factor
            if lam >= p.lambda_upper_bound:
                break
        converged = gtsam.checkConvergence(
            p.relative_error_tol, p.absolute_error_tol, p.error_tol, previous_error, error
        )
        if iterations >= p.max_iterations or converged or not math.isfinite(previous_error):
            return BandedSolution(c, u, iterations, initial_error, error, lam)
