"""The rows of B teams' episodes, logged step by step, as one `EpisodeTrace` per team.

Every rollout records through this one class: a single env as a batch of one
(`WorldState.batch`), a batched world with its B teams.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from mrcap_env.metrics.episode import EpisodeTrace
from mrcap_env.state import BatchState

_KEYS = ("t", "pose", "robots", "alive", "clearance", "contact", "force", "slip")


class TraceRecorder:
    """Per-step measurements of B teams' episodes.

    Args:
        n_teams: Number of teams B.
    """

    def __init__(self, n_teams: int) -> None:
        self.rows: list[dict[str, list]] = [{k: [] for k in _KEYS} for _ in range(n_teams)]

    def log(self, state: BatchState, teams: Iterable[int] | None = None) -> None:
        """Append the state of each of `teams` (default every team) to its rows."""
        for b in range(len(self.rows)) if teams is None else teams:
            row = self.rows[b]
            row["t"].append(float(state.time[b]))
            row["pose"].append(state.payload_pose[b].copy())
            row["robots"].append(state.robot_poses[b, :, :2].copy())
            row["alive"].append(state.robot_alive[b].copy())
            row["clearance"].append(float(state.clearance[b]))
            row["contact"].append(bool(state.contact[b]))
            row["force"].append(state.joint_force[b].copy())
            row["slip"].append(np.abs(state.lateral_speed[b]))

    def sim_time(self, b: int) -> float:
        """Team b's last logged sim time [s]."""
        return self.rows[b]["t"][-1]

    def trace(
        self,
        b: int,
        *,
        start: np.ndarray,
        goal: np.ndarray,
        obstacles: np.ndarray,
        goal_tolerance: float,
        success: bool,
        optimization_time_s: float = 0.0,
    ) -> EpisodeTrace:
        """Team b's trace; `start`, `goal` (>= 2,) [m], `obstacles` (M, 3) [m] its episode's."""
        row = self.rows[b]
        pose = np.array(row["pose"])
        return EpisodeTrace(
            times=np.array(row["t"]),
            centroid_xy=pose[:, :2],
            centroid_heading=pose[:, 2],
            robot_xy=np.array(row["robots"]),
            alive=np.array(row["alive"]),
            start_xy=np.asarray(start)[:2],
            goal_xy=np.asarray(goal)[:2],
            obstacles=obstacles,
            clearance=np.array(row["clearance"]),
            contacts=np.array(row["contact"]),
            joint_force=np.array(row["force"]),
            lateral_speed=np.array(row["slip"]),
            optimization_time_s=optimization_time_s,
            goal_tolerance=goal_tolerance,
            success=bool(success),
        )
