"""What every centroid planner is: `plan(...)` one step at a time, returning a `PlanResult`.

The pure simulation (`policies.kinematic.pure_simulation.simulate`) and the closed-loop expert
(`policies.expert.PlannerExpert`) drive a `Planner` and nothing more, so the factor graph
and the MPC baselines run through the same robot pipeline. `policies.planning.factory` builds
them by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
PlanStatus = Literal["ok", "early_exit", "not_converged", "failed"]


@dataclass(frozen=True)
class PlanResult:
    """One replanning step.

    Attributes:
        poses_xy: Plan (N+1, 2), m: reference below k, the current position at k, optimised after.
        controls_xy: Velocities (N, 2), m/s: u_ref below k, optimised from k on; ``[k]`` is run.
        status: ``"ok"``, ``"early_exit"`` (E(x0) <= error_tol: initial values returned),
            ``"not_converged"`` (iteration cap or λ bound reached) or ``"failed"`` (the solver
            raised or returned non-finite values; a safe plan is returned).
        iterations: Solver iterations (the factor graph: successful LM iterations).
        initial_error: The solver's error at the initial values (dimensionless).
        final_error: Its error at the returned values.
        solve_time_s: Wall time of problem build, solve and read-out, s.
    """

    poses_xy: FloatArray
    controls_xy: FloatArray
    status: PlanStatus
    iterations: int
    initial_error: float
    final_error: float
    solve_time_s: float


class Horizon(Protocol):
    """The part of a planner's parameters its callers read: the run's steps and time step."""

    @property
    def N(self) -> int: ...

    @property
    def Ts(self) -> float: ...


class Planner(Protocol):
    """A centroid planner: replans from step k to the terminal step N of a fixed reference.

    ``params`` carries ``N`` (steps) and ``Ts`` (s), which fix the reference both callers build.
    ``plan`` never raises on a solver failure: it returns ``status="failed"`` and a safe plan.
    """

    @property
    def params(self) -> Horizon: ...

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
        """Replan at step k.

        Args:
            k: Current step, 0 <= k < N.
            current_xy: Measured centroid position (2,), m.
            previous_plan_xy: Last plan (N+1, 2), m (the reference at k = 0).
            reference_xy: Reference positions r (N+1, 2), m; r_N is the goal.
            u_ref_xy: Reference velocities (N, 2), m/s.
            obstacles: (M, 2) points or (M, 3) discs (x, y, ρ), m; None for none.
            no_obstacle: Solve without obstacles (benchmark floor).
        """
        ...


__all__ = ["FloatArray", "Horizon", "PlanResult", "PlanStatus", "Planner"]
