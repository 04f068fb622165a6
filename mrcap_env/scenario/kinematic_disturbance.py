"""A disturbance placed by plan step, for the paper's pure kinematic simulation.

The pure simulation has no clock: it shifts the team after the motion of a plan step. A
scenario file may give that step, the time (the physics world's), or both; these helpers map
one onto the other with the planner's step period Ts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mrcap_env.scenario.config import Disturbance


@dataclass(frozen=True, kw_only=True)
class StepDisturbance(Disturbance):
    """A `Disturbance` that also names a plan step, for the pure kinematic simulation.

    The pure simulation shifts every robot by (dx, dy) after the motion of plan step `step`; the
    physics world shifts the team at `time`.
    """

    step: int
    """Plan step k (0 <= k < N) after whose motion the pure simulation applies the shift."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.step, bool) or not isinstance(self.step, int) or self.step < 0:
            raise ValueError(f"disturbance.step={self.step!r}: must be an integer >= 0")


def plan_step_time(step: int, Ts: float) -> float:
    """Nominal end of the motion of plan step `step`, (step + 1) Ts [s] (Ts in s)."""
    return (step + 1) * Ts


def plan_step_at(time: float, Ts: float) -> int:
    """The plan step whose nominal motion, (k Ts, (k + 1) Ts] [s], holds `time` (0 at t = 0).

    The inverse of `plan_step_time`: a disturbance given only a `time` happens after this
    step in the pure simulation.
    """
    return max(0, math.ceil(time / Ts - 1e-9) - 1)


__all__ = ["StepDisturbance", "plan_step_at", "plan_step_time"]
