"""Parameters of the HQP baseline (`policies.planning.hqp.HQPPlanner`), in SI units."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

from mrcap_env.metrics.episode import SYSTEM_RADIUS_M

GoalTracking = Literal["goal", "reference"]
QP_SOLVERS = ("quadprog", "clarabel")
"""`qpsolvers` back-ends the planner accepts (dense, exact on these tiny problems)."""

_POSITIVE = ("Ts", "system_radius", "sensing_range", "max_speed", "regularization")


@dataclass(frozen=True, kw_only=True)
class HQPParams:
    """The task stack and its constants; `matching` copies N, Ts and the radii of a factor graph.

    The levels, highest priority first: (1) rigid formation and wheel limits, (2) obstacle
    avoidance from the obstacles within `sensing_range`, (3) goal tracking.
    """

    N: int = 20
    """Number of steps of the run; the goal is due at step N."""
    Ts: float = 8.0
    """Step duration: each solved velocity is held for Ts (s)."""
    system_radius: float = SYSTEM_RADIUS_M
    """Radius of the transported system (m)."""
    margin: float = 0.01
    """The avoidance task keeps the centroid R_o = system radius + margin + ρ_o from every
    visible obstacle's centre (m)."""
    sensing_range: float = 3.5
    """Obstacles whose edge is within this distance of the centroid are seen (m)."""
    max_speed: float = 0.26
    """Wheel rim speed limit, hence the translation speed limit of the rigid team (m/s)."""
    speed_sides: int = 16
    """Sides of the regular polygon inscribed in the speed disc (the linear wheel limits)."""
    damper_gain: float = 0.5
    """Velocity-damper gain ξ in (0, 1]: one step may close at most ξ of the gap to R_o."""
    goal_tracking: GoalTracking = "goal"
    """``"goal"``: v = (r_N - p_k) / ((N - k) Ts), the straight run to the goal from where the
    team is; ``"reference"``: v = (r_{k+1} - p_k) / Ts, the reference's next pose."""
    regularization: float = 1e-6
    """Weight of ½‖v‖² in every level's QP, so each has a unique solution (s²/m²)."""
    solver: str = "quadprog"
    """QP back-end of `qpsolvers`; one of `QP_SOLVERS`."""

    def __post_init__(self) -> None:
        if not isinstance(self.N, int) or isinstance(self.N, bool) or self.N < 1:
            raise ValueError(f"hqp.N must be a positive int, got {self.N!r}")
        for name in _POSITIVE:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"hqp.{name} must be positive and finite, got {value!r}")
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise ValueError(f"hqp.margin must be finite and >= 0, got {self.margin!r}")
        if not isinstance(self.speed_sides, int) or self.speed_sides < 4:
            raise ValueError(f"hqp.speed_sides must be an int >= 4, got {self.speed_sides!r}")
        if not 0 < self.damper_gain <= 1:
            raise ValueError(f"hqp.damper_gain must be in (0, 1], got {self.damper_gain!r}")
        if self.goal_tracking not in GoalTracking.__args__:
            raise ValueError(
                f"hqp.goal_tracking must be one of {GoalTracking.__args__}, "
                f"got {self.goal_tracking!r}"
            )
        if self.solver not in QP_SOLVERS:
            raise ValueError(f"hqp.solver must be one of {QP_SOLVERS}, got {self.solver!r}")

    @property
    def keep_out(self) -> float:
        """Distance R = system_radius + margin kept from a point obstacle's centre (m)."""
        return self.system_radius + self.margin

    def matching(self, planner: object) -> HQPParams:
        """These parameters with the factor graph's N, Ts and system radius."""
        return dataclasses.replace(
            self,
            N=planner.N,  # type: ignore[attr-defined]
            Ts=planner.Ts,  # type: ignore[attr-defined]
            system_radius=planner.system_radius,  # type: ignore[attr-defined]
        )


__all__ = ["QP_SOLVERS", "GoalTracking", "HQPParams"]
