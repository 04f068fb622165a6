"""Parameters of the paper's NLopt MPC baselines, MPC-C and MPC-P (a reconstruction).

The authors' repository has no MPC code. The paper fixes: NLopt; G = augmented Lagrangian
(AUGLAG), GF = COBYLA; MPC-C puts the motion model and the obstacles as constraints, MPC-P as
penalties; a 2-step horizon on the centroid; Table II's weights and tolerances; "within 2000
iterations". Everything else is a choice made here, and each field's docstring says which.

The two columns of Table II (weights, i.e. inverse squared units):

| term | MPC-C | MPC-P |
|---|---|---|
| state w_x | 1 m⁻² | 1 m⁻² |
| terminal w_T | 1e3 m⁻² | 1 m⁻² |
| control w_u | 1e-3 m⁻² s² | 1 m⁻² s² |
| motion model w_m | constraint | 0.1 m⁻² |
| obstacle w_o | constraint | 1 |
| tolerances (relative / absolute / error) | 1e-4 | 1e-2 |

Use :meth:`MPCParams.paper` for a column; the plain defaults are MPC-C G.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from policies.planning.params import FactorGraphParams

_FG = FactorGraphParams()

Form = Literal["C", "P"]
Algorithm = Literal["G", "GF"]
TerminalTarget = Literal["horizon_reference", "goal"]
ObstacleSelection = Literal["all", "near_reference"]
LocalAlgorithm = Literal["LD_MMA", "LD_LBFGS", "LD_SLSQP", "LD_CCSAQ"]

_POSITIVE = ("Ts", "w_state", "w_control", "system_radius", "relative_tol", "absolute_tol")
_NON_NEGATIVE = ("w_terminal", "w_motion", "w_obstacle", "safety_radius", "error_tol")


@dataclass(frozen=True, kw_only=True)
class MPCParams:
    """One MPC baseline: formulation, solver, weights and stopping rules (SI units).

    At step k the decision vector is z = (v_k..v_{k+H-1}, p_{k+1}..p_{k+H}) ∈ ℝ^{4H}: world-frame
    centroid velocities (m/s) and positions (m), with H = min(horizon, N - k) and p_k the
    measured centroid. The objective, for both forms, is

        f = w_x Σ_{n=k+1}^{k+H} ‖p_n - r_n‖² + w_T ‖p_{k+H} - t‖²
            + w_u Σ_{n=k}^{k+H-1} ‖v_n - v_ref,n‖²

    (no ½: Table II's numbers are weights), with t the terminal target. MPC-C adds the
    constraints p_{n+1} - p_n - T v_n = 0 and R_o - ‖p_n - o‖ ≤ 0; MPC-P adds the penalties
    w_m Σ ‖p_{n+1} - p_n - T v_n‖² + w_o Σ_n Σ_o max(0, 1 - ‖p_n - o‖ / R_o)², the hinge of the
    factor graph (R_o = R + ρ_o for a disc obstacle of radius ρ_o). Only v_k is executed.
    """

    form: Form = "C"
    """``"C"``: motion model and obstacles as constraints; ``"P"``: as penalties (paper)."""
    algorithm: Algorithm = "G"
    """``"G"``: NLopt ``LD_AUGLAG`` with analytic gradients; ``"GF"``: ``LN_COBYLA`` (paper).
    COBYLA handles MPC-C's equality and inequality constraints directly."""
    local_algorithm: LocalAlgorithm = "LD_LBFGS"
    """Inner optimiser of AUGLAG (G only); its problem is unconstrained, so any of the four
    works. The paper names none (``LD_AUGLAG`` alone would use LD_MMA). Choice made here:
    LD_LBFGS, measured on Exp 1 and its 0-7 obstacle sets (MPC-C G): every step converged,
    with about 2.5x fewer evaluations than LD_MMA and LD_CCSAQ; LD_SLSQP ended one step at
    the evaluation cap in a far, feasible local minimum (|v| ~ 100 m/s, velocities are not
    bounded). AUGLAG's max(0, ·)² inequality penalty is only C¹, which can make LBFGS fail
    (docs/design-notes.md, "MPC baselines are a reconstruction"): that is a ``"failed"`` step
    with a safe fallback, not an exception."""
    N: int = _FG.N
    """Number of steps of the run; the same reference as the factor graph's, so the two compare."""
    Ts: float = _FG.Ts
    """Time step T of the motion model p_{n+1} = p_n + T v_n (s)."""
    horizon: int = 2
    """Receding horizon H (steps); the paper's 2. Shrinks to N - k at the end of the run."""
    w_state: float = 1.0
    """State weight w_x on ‖p_n - r_n‖² (m⁻²); tracks the reference, not the previous plan."""
    w_terminal: float = 1e3
    """Terminal weight w_T on ‖p_{k+H} - t‖² (m⁻²)."""
    w_control: float = 1e-3
    """Control weight w_u on ‖v_n - v_ref,n‖² (m⁻² s²)."""
    w_motion: float = 0.1
    """Motion-model penalty weight w_m (m⁻²); MPC-P only (MPC-C: constraint)."""
    w_obstacle: float = 1.0
    """Obstacle hinge penalty weight w_o (dimensionless); MPC-P only (MPC-C: constraint)."""
    terminal_target: TerminalTarget = "horizon_reference"
    """Target t of the terminal term. Choice made here: the reference at the horizon end
    r_{k+H}. ``"goal"`` (r_N) is the alternative reading; with w_T = 1e3 and
    unbounded velocities it makes MPC-C leap toward the goal."""
    system_radius: float = _FG.system_radius
    """Radius of the transported system (m); as the factor graph's."""
    safety_radius: float = _FG.safety_radius
    """Extra clearance (m); the obstacle radius is R = system + safety radius = 0.75 m, the same
    R as the factor graph's hinge."""
    obstacle_selection: ObstacleSelection = "all"
    """Which obstacles constrain / penalise p_{k+1..k+H}. Choice made here: ``"all"``
    (every obstacle at every horizon state, as the paper's Eq. 6 states); ``"near_reference"``
    keeps an obstacle for p_n only if ‖r_n - o‖ < R_o, like the factor graph's gating."""
    max_evaluations: int = 2000
    """NLopt ``maxeval`` (objective evaluations), the paper's "within 2000 iterations"; also
    given to AUGLAG's inner optimiser."""
    relative_tol: float = 1e-4
    """Table II relative tolerance → NLopt ``ftol_rel`` (outer and inner optimiser)."""
    absolute_tol: float = 1e-4
    """Table II absolute tolerance → NLopt ``ftol_abs`` (units of f; outer and inner)."""
    error_tol: float = 1e-4
    """Table II error tolerance. MPC-C: the tolerance of every constraint (m); a result whose
    largest violation exceeds it is reported as ``"not_converged"``. MPC-P: NLopt ``stopval``
    (stop once f ≤ error_tol), mirroring GTSAM's errorTol early exit."""

    def __post_init__(self) -> None:
        _one_of(self, "form", Form)
        _one_of(self, "algorithm", Algorithm)
        _one_of(self, "local_algorithm", LocalAlgorithm)
        _one_of(self, "terminal_target", TerminalTarget)
        _one_of(self, "obstacle_selection", ObstacleSelection)
        for name in ("N", "horizon", "max_evaluations"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        for name in _POSITIVE:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        for name in _NON_NEGATIVE:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")

    @property
    def obstacle_radius(self) -> float:
        """R = system_radius + safety_radius for a point obstacle (m)."""
        return self.system_radius + self.safety_radius

    @property
    def label(self) -> str:
        """Short name, e.g. ``"MPC-C G"``."""
        return f"MPC-{self.form} {self.algorithm}"

    @classmethod
    def paper(cls, form: Form = "C", algorithm: Algorithm = "G", **overrides: Any) -> MPCParams:
        """Table II's column for ``form`` (MPC-C or MPC-P), then ``overrides``."""
        columns: dict[str, dict[str, float]] = {
            "C": {"w_state": 1.0, "w_terminal": 1e3, "w_control": 1e-3, "tol": 1e-4},
            "P": {
                "w_state": 1.0,
                "w_terminal": 1.0,
                "w_control": 1.0,
                "w_motion": 0.1,
                "w_obstacle": 1.0,
                "tol": 1e-2,
            },
        }
        if form not in columns:
            raise ValueError(f"form must be 'C' or 'P', got {form!r}")
        values: dict[str, Any] = dict(columns[form])
        tol = values.pop("tol")
        values.update(relative_tol=tol, absolute_tol=tol, error_tol=tol)
        values.update(overrides)
        return cls(form=form, algorithm=algorithm, **values)

    @classmethod
    def from_spec(cls, spec: str, **overrides: Any) -> MPCParams:
        """Parse ``"C"``, ``"P:GF"``, ``"mpc-c:gf"`` … (form, optional algorithm; any case)."""
        text = spec.strip().upper().removeprefix("MPC-").removeprefix("MPC")
        form, _, algorithm = text.partition(":")
        algorithm = algorithm or "G"
        if form not in ("C", "P") or algorithm not in ("G", "GF"):
            raise ValueError(f"MPC spec must be 'C' or 'P' with ':G' or ':GF', got {spec!r}")
        return cls.paper(form, algorithm, **overrides)  # type: ignore[arg-type]

    def matching(self, planner: FactorGraphParams) -> MPCParams:
        """These parameters with the factor graph's N, Ts, system and safety radius, so both
        planners solve the same task (same reference, same obstacle radius R)."""
        return dataclasses.replace(
            self,
            N=planner.N,
            Ts=planner.Ts,
            system_radius=planner.system_radius,
            safety_radius=planner.safety_radius,
        )


def _one_of(params: MPCParams, name: str, kind: Any) -> None:
    value = getattr(params, name)
    if value not in kind.__args__:
        raise ValueError(f"{name} must be one of {kind.__args__}, got {value!r}")


__all__ = ["Algorithm", "Form", "LocalAlgorithm", "MPCParams", "ObstacleSelection"]
