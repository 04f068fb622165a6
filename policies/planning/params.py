"""Parameters of the MR.CAP factor-graph centroid planner.

The defaults are the authors' code at HEAD (``h2jaafar/mr.cap`` 663a73d). Every noise value
is a standard deviation σ, as the code passes it to ``noiseModel.Diagonal.Sigmas``; GTSAM's
error is ½ Σ ‖residual / σ‖². The paper's Table II is available as
:meth:`FactorGraphParams.paper_table2` (docs/design-notes.md, "Noise values are standard
deviations").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from mrcap_env.metrics.episode import SYSTEM_RADIUS_M

ObstacleGating = Literal["reference", "symmetric"]
LinearSolver = Literal[
    "MULTIFRONTAL_CHOLESKY",
    "MULTIFRONTAL_QR",
    "SEQUENTIAL_CHOLESKY",
    "SEQUENTIAL_QR",
    "BANDED_CHOLESKY",
]
Ordering = Literal["COLAMD", "METIS"]

_SIGMA_FIELDS = {
    "sigma_state": 3,
    "sigma_control": 3,
    "sigma_motion": 2,
    "sigma_anchor": 3,
}
_POSITIVE_FIELDS = (
    "Ts",
    "sigma_obstacle",
    "system_radius",
    "relative_error_tol",
    "absolute_error_tol",
    "lambda_initial",
    "lambda_upper_bound",
)


@dataclass(frozen=True, kw_only=True)
class FactorGraphParams:
    """Factor graph, noise models and Levenberg-Marquardt settings (SI units).

    The θ entries of the σ triples are kept for parity with the code and Table II. The heading is
    inert in the code (no dynamics factor touches it), so the planner works on (x, y)
    only and uses the first two entries.
    """

    N: int = 20
    """Number of steps; the horizon runs from the current step k to the fixed terminal N."""
    Ts: float = 8.0
    """Time step T of the motion model p_{j+1} = p_j + T u_j (s)."""
    sigma_state: tuple[float, float, float] = (1.0, 1.0, 0.2)
    """σ of the state prior on C_{k+1..N-1} (m, m, rad)."""
    sigma_control: tuple[float, float, float] = (1.0, 1.0, 0.01)
    """σ of the control prior on U_{k..N-1} toward u_ref (m/s, m/s, rad/s)."""
    sigma_motion: tuple[float, float] = (1e-3, 1e-3)
    """σ of the 2-D motion residual p_j + T u_j - p_{j+1} (m, m)."""
    sigma_anchor: tuple[float, float, float] = (1e-3, 1e-3, 1e-2)
    """σ of the terminal anchor of C_N at the goal (m, m, rad)."""
    sigma_obstacle: float = 0.1
    """σ of the obstacle hinge max(0, 1 - d/R) (dimensionless)."""
    system_radius: float = SYSTEM_RADIUS_M
    """Radius of the transported system; also the collision-check radius (m)."""
    safety_radius: float = 0.25
    """Extra clearance; the obstacle factor radius is R = system + safety radius (m)."""
    obstacle_avoidance: bool = True
    """Add obstacle factors and take the state-prior means from the previous plan (else the
    reference), as the code's flag does."""
    obstacle_gating: ObstacleGating = "reference"
    """Which states get an obstacle factor at iteration k (effective radius R_o = R + ρ_o).

    ``"reference"`` (the code): o is active at j = k+1..N-1 iff ‖r_j - o‖ < R_o, and the factor
    goes on C_{j+1}; depends on the direction of travel (docs/design-notes.md, "Obstacle
    gating").
    ``"symmetric"``: the factor goes on C_j, j = k+1..N, iff ‖r_j - o‖ < R_o or
    ‖P_j - o‖ < R_o, with P the previous plan; independent of the direction of travel.
    """
    max_iterations: int = 2000
    """LM maximum number of (successful) iterations."""
    relative_error_tol: float = 0.1
    """LM relative decrease threshold (dimensionless)."""
    absolute_error_tol: float = 0.1
    """LM absolute decrease threshold (units of the ½-scaled error)."""
    error_tol: float = 0.1
    """LM total error threshold; at or below it GTSAM returns the initial values untouched."""
    lambda_initial: float = 1e-5
    """LM initial damping λ₀."""
    lambda_factor: float = 10.0
    """LM damping multiplier on a failed / divisor on a successful trial."""
    lambda_upper_bound: float = 1e5
    """LM gives up once λ reaches this bound."""
    linear_solver: LinearSolver = "SEQUENTIAL_QR"
    """GTSAM linear solver; the code runs SEQUENTIAL_QR (its GUI label says MULTIFRONTAL_QR).

    ``"BANDED_CHOLESKY"`` (:meth:`fast`) solves the same graph with the same LM schedule on its
    banded normal equations in NumPy/LAPACK (`policies.planning.banded`): iterates equal
    GTSAM's to rounding, several times faster; ``ordering`` is then unused (chain order)."""
    ordering: Ordering = "METIS"
    """GTSAM elimination ordering (the code's METIS)."""

    def __post_init__(self) -> None:
        if not isinstance(self.N, int) or isinstance(self.N, bool) or self.N < 1:
            raise ValueError(f"N must be a positive int, got {self.N!r}")
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise ValueError(f"max_iterations must be a positive int, got {self.max_iterations!r}")
        for name, size in _SIGMA_FIELDS.items():
            value = getattr(self, name)
            if len(value) != size or not all(_is_positive(v) for v in value):
                raise ValueError(f"{name} must be {size} positive finite σ's, got {value!r}")
        for name in _POSITIVE_FIELDS:
            if not _is_positive(getattr(self, name)):
                raise ValueError(f"{name} must be positive and finite, got {getattr(self, name)!r}")
        for name in ("safety_radius", "error_tol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not self.lambda_factor > 1.0:
            raise ValueError(f"lambda_factor must be > 1, got {self.lambda_factor!r}")
        if self.obstacle_gating not in ("reference", "symmetric"):
            raise ValueError(
                f"obstacle_gating must be 'reference' or 'symmetric', got {self.obstacle_gating!r}"
            )
        if self.linear_solver not in LinearSolver.__args__:
            raise ValueError(f"linear_solver not supported: {self.linear_solver!r}")
        if self.ordering not in Ordering.__args__:
            raise ValueError(f"ordering not supported: {self.ordering!r}")

    @property
    def factor_radius(self) -> float:
        """Obstacle factor radius R = system_radius + safety_radius for a point obstacle (m)."""
        return self.system_radius + self.safety_radius

    @classmethod
    def fast(cls, **overrides: object) -> FactorGraphParams:
        """The code's parameters solved by ``linear_solver="BANDED_CHOLESKY"``: the same
        plans to rounding (tests/policies/planning/test_banded.py), a fraction of the time."""
        values: dict[str, object] = {"linear_solver": "BANDED_CHOLESKY", **overrides}
        return cls(**values)  # type: ignore[arg-type]

    @classmethod
    def paper_table2(cls, **overrides: object) -> FactorGraphParams:
        """The paper's Table II ("Ours"), its covariances read as variances (σ = √value).

        State and terminal (1, 1, 0.2)·1e-1, control (1, 1)·1e-1, motion (1, 1)·1e-4 (its θ
        entry has no residual here), obstacle 0.01, all three tolerances 1e-2.
        """
        state = tuple(math.sqrt(v * 1e-1) for v in (1.0, 1.0, 0.2))
        values: dict[str, object] = {
            "sigma_state": state,
            "sigma_anchor": state,
            "sigma_control": (math.sqrt(1e-1), math.sqrt(1e-1), 0.01),
            "sigma_motion": (math.sqrt(1e-4), math.sqrt(1e-4)),
            "sigma_obstacle": math.sqrt(1e-2),
            "relative_error_tol": 1e-2,
            "absolute_error_tol": 1e-2,
            "error_tol": 1e-2,
        }
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]


MPC_SECTION = "mpc"
"""Key of a scenario's `planner` section that holds `MPCParams` overrides, not FG ones."""


def factor_graph_overrides(planner: dict) -> dict:
    """A scenario's `planner` section without its MPC sub-section."""
    return {key: value for key, value in planner.items() if key != MPC_SECTION}


def _is_positive(value: float) -> bool:
    return math.isfinite(value) and value > 0.0


__all__ = [
    "MPC_SECTION",
    "FactorGraphParams",
    "LinearSolver",
    "ObstacleGating",
    "Ordering",
    "factor_graph_overrides",
]
