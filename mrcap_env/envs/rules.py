"""What a step of `mrcap/Transport-v0` scores and reports, for B teams at once.

The single env (`TransportEnv`, a batch of one) and the vector env (`TransportVectorEnv`) both
take their reward terms, success, termination, truncation and `info` from `TeamRules`, so the
two cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.geodesic import GeodesicField, GeodesicFields
from mrcap_env.state import BatchState

REWARD_TERMS = ("progress", "collision", "joint_stress", "effort", "success", "geodesic")

_SCALAR: dict[str, Callable[[Any], Any]] = {
    "is_success": bool,
    "contact": bool,
    "clipped": int,
    "alive": np.copy,
}
"""How one team's entry of an `info` array becomes the single env's value (default float)."""


@dataclass(frozen=True)
class Outcome:
    """One step's result for every team, (B,) arrays."""

    terms: dict[str, np.ndarray]
    """Unweighted reward terms by name (`REWARD_TERMS`)."""
    reward: np.ndarray
    """Weighted sum of the terms."""
    success: np.ndarray
    """The centroid is within the goal tolerance, slower than the settle speed."""
    terminated: np.ndarray
    """Success, or no robot left powered."""
    truncated: np.ndarray
    """Not terminated, and the time limit is reached."""
    distance: np.ndarray
    """Distance of the centroid to the goal [m]."""
    geodesic: np.ndarray
    """Geodesic distance of the centroid to the goal [m] (0 for a team without the term)."""


class TeamRules:
    """Reward weights, goal tolerances and time limits of B teams, applied to their states.

    Args:
        scenarios: One scenario per team.
    """

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        def column(values: list[float]) -> np.ndarray:
            return np.asarray(values, dtype=float)

        self.weights = np.array([[getattr(s.reward, k) for k in REWARD_TERMS] for s in scenarios])
        """(B, terms) reward weights."""
        self.wheel_limit = column([s.robot.max_wheel_speed for s in scenarios])
        """(B,) wheel speed limits [rad/s]."""
        self.time_limit = column([s.time_limit for s in scenarios])
        """(B,) time limits [s]."""
        self.tolerance = column([s.goal_tolerance for s in scenarios])
        self.settle = column([s.settle_speed for s in scenarios])
        self.radius = column([s.team_radius for s in scenarios])
        self.shaped = self.weights[:, REWARD_TERMS.index("geodesic")] != 0
        """(B,) teams whose reward has the geodesic term (only they build a distance field)."""
        self.fields = GeodesicFields(len(scenarios)) if self.shaped.any() else None

    def new_layout(
        self, b: int, start: np.ndarray, goal: np.ndarray, obstacles: np.ndarray
    ) -> None:
        """Team b's episode layout (at its reset): its geodesic distance field, if it has the
        term (a few ms)."""
        if self.shaped[b]:
            field = GeodesicField(start[:2], goal[:2], obstacles, float(self.radius[b]))
            self.fields.set(b, field)

    def geodesic(self, state: BatchState) -> np.ndarray:
        """(B,) geodesic distance of each centroid to its goal [m]; 0 for teams without the
        term."""
        if self.fields is None:
            return np.zeros(len(self.shaped))
        if not self.fields.ready[self.shaped].all():
            raise RuntimeError("a team with the geodesic term has no distance field: reset it")
        return np.where(self.shaped, self.fields(state.payload_pose[:, :2]), 0.0)

    @staticmethod
    def distances(state: BatchState, goal: np.ndarray) -> np.ndarray:
        """(B,) distance of each centroid to its goal (B, 3) [m]."""
        pose = state.payload_pose
        return np.hypot(goal[:, 0] - pose[:, 0], goal[:, 1] - pose[:, 1])

    def outcome(
        self,
        state: BatchState,
        goal: np.ndarray,
        previous: np.ndarray,
        wheels: np.ndarray,
        previous_geodesic: np.ndarray,
    ) -> Outcome:
        """Score the step that led to `state`.

        Args:
            state: The teams' states after the step.
            goal: (B, 3) goal poses [m, m, rad].
            previous: (B,) distances to the goal before the step [m].
            wheels: (B, I, 2) wheel speeds commanded for the step [rad/s].
            previous_geodesic: (B,) geodesic distances before the step (`geodesic`) [m].
        """
        distance = self.distances(state, goal)
        geodesic = self.geodesic(state)
        twist = state.payload_twist
        speed = np.hypot(twist[:, 0], twist[:, 1])
        success = (distance <= self.tolerance) & (speed <= self.settle)
        alive = state.robot_alive
        driven = wheels if alive.all() else np.where(alive[..., None], wheels, 0.0)
        terms = {
            "progress": previous - distance,
            "collision": state.contact.astype(float),
            "joint_stress": state.joint_force.max(axis=1, initial=0.0),
            "effort": ((driven / self.wheel_limit[:, None, None]) ** 2).sum(axis=(1, 2)),
            "success": success.astype(float),
            # Potential-based (Phi = -geodesic distance, undiscounted): the terms of an
            # episode sum to the geodesic distance of its start minus that of its end.
            "geodesic": previous_geodesic - geodesic,
        }
        # Summed in REWARD_TERMS order, as a sum of the weighted terms one by one would.
        reward = (self.weights * np.stack(list(terms.values()), axis=1)).sum(axis=1)
        terminated = success | ~alive.any(axis=1)
        truncated = ~terminated & (state.time >= self.time_limit - 1e-9)
        return Outcome(terms, reward, success, terminated, truncated, distance, geodesic)

    @staticmethod
    def info(
        state: BatchState,
        terms: dict[str, np.ndarray],
        clipped: np.ndarray,
        success: np.ndarray,
        distance: np.ndarray,
        *,
        copy: bool = True,
    ) -> dict[str, Any]:
        """The step's `info`: flat, every entry a (B, ...) array (the reward terms as
        `reward_<term>`), so that vector envs, TorchRL and Minari stack it as it is.

        With `copy` (the default) no entry shares memory with the arguments or another entry;
        without, entries may be views (for a caller that only reads them).
        """
        own = np.array if copy else np.asarray
        return {
            **{f"reward_{k}": own(v, dtype=float) for k, v in terms.items()},
            "is_success": own(success, dtype=bool),
            "time": own(state.time, dtype=float),
            "distance_to_goal": own(distance, dtype=float),
            "clearance": own(state.clearance, dtype=float),
            "contact": own(state.contact, dtype=bool),
            "max_joint_force": own(terms["joint_stress"], dtype=float),
            "max_lateral_slip": np.abs(state.lateral_speed).max(axis=1, initial=0.0),
            "alive": own(state.robot_alive),
            "clipped": own(clipped, dtype=int),
        }

    @staticmethod
    def team_info(info: dict[str, Any], b: int) -> dict[str, Any]:
        """Team b's entries of a batched `info`, as the single env reports them (Python
        numbers and bools, `alive` an (I,) array)."""
        return {key: _SCALAR.get(key, float)(value[b]) for key, value in info.items()}
