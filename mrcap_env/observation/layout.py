"""The observation vector: one layout object names every slice, builds and decodes it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from mrcap_env.state import WorldState


def consecutive_slices(sizes: dict[str, int]) -> dict[str, slice]:
    """Name -> slice of a flat vector holding blocks of the given sizes in order."""
    out, start = {}, 0
    for name, size in sizes.items():
        out[name] = slice(start, start + size)
        start += size
    return out


@dataclass(frozen=True)
class ObservationLayout:
    """Fixed-shape float32 observation for I robots and K obstacle slots.

    All positions and velocities are in the world frame's axes (translated, never rotated), so
    a planner can rebuild the world up to a translation: put the goal at the origin.

    | slice            | size  | meaning                                                     |
    |------------------|-------|-------------------------------------------------------------|
    | `payload_to_goal`| 2     | goal minus payload centroid position [m]                    |
    | `payload_heading`| 2     | cos, sin of the payload heading                             |
    | `payload_twist`  | 3     | payload vx, vy [m/s], yaw rate [rad/s]                      |
    | `start_to_goal`  | 2     | goal minus the start of the initial straight path [m]       |
    | `start_heading`  | 2     | cos, sin of the start heading                               |
    | `robot_offset`   | 2 I   | each robot's centre in the payload frame [m]                |
    | `robot_heading`  | 2 I   | cos, sin of each robot's heading                            |
    | `robot_wheels`   | 2 I   | measured left/right wheel speeds / speed limit (about -1..1) |
    | `robot_alive`    | I     | 1 while attached and powered, else 0                        |
    | `obstacles`      | 4 K   | nearest obstacles: dx, dy from payload, radius [m]; 1 if present |
    | `time_left`      | 1     | fraction of the time limit still left                       |
    """

    n_robots: int
    n_obstacles: int

    @cached_property
    def slices(self) -> dict[str, slice]:
        """Name -> slice of the flat vector."""
        sizes = {
            "payload_to_goal": 2,
            "payload_heading": 2,
            "payload_twist": 3,
            "start_to_goal": 2,
            "start_heading": 2,
            "robot_offset": 2 * self.n_robots,
            "robot_heading": 2 * self.n_robots,
            "robot_wheels": 2 * self.n_robots,
            "robot_alive": self.n_robots,
            "obstacles": 4 * self.n_obstacles,
            "time_left": 1,
        }
        return consecutive_slices(sizes)

    @property
    def size(self) -> int:
        """Length of the flat vector."""
        return self.slices["time_left"].stop

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 bounds of every entry: generous for lengths, tight for the rest."""
        low = np.full(self.size, -1e4, dtype=np.float32)
        high = np.full(self.size, 1e4, dtype=np.float32)
        for name in ("payload_heading", "start_heading", "robot_heading"):
            low[self.slices[name]], high[self.slices[name]] = -1.0, 1.0
        for name in ("robot_alive", "time_left"):
            low[self.slices[name]], high[self.slices[name]] = 0.0, 1.0
        return low, high

    def build(
        self,
        state: WorldState,
        start: np.ndarray,
        goal: np.ndarray,
        obstacles: np.ndarray,
        max_wheel_speed: float,
        time_limit: float,
    ) -> np.ndarray:
        """Assemble the observation from a world state and the episode's layout.

        Called at every env step, so it writes into one buffer through views (few NumPy calls).
        """
        s = self.slices
        n, k = self.n_robots, self.n_obstacles
        obs = np.empty(self.size, dtype=np.float64)
        pose = state.payload_pose
        x, y, heading = float(pose[0]), float(pose[1]), float(pose[2])
        c, si = math.cos(heading), math.sin(heading)
        obs[s["payload_to_goal"]] = goal[0] - x, goal[1] - y
        obs[s["payload_heading"]] = c, si
        obs[s["payload_twist"]] = state.payload_twist
        obs[s["start_to_goal"]] = goal[0] - start[0], goal[1] - start[1]
        obs[s["start_heading"]] = math.cos(start[2]), math.sin(start[2])
        robots = state.robot_poses
        dx, dy = robots[:, 0] - x, robots[:, 1] - y
        local = obs[s["robot_offset"]].reshape(n, 2)
        local[:, 0] = c * dx + si * dy
        local[:, 1] = -si * dx + c * dy
        headings = obs[s["robot_heading"]].reshape(n, 2)
        headings[:, 0] = np.cos(robots[:, 2])
        headings[:, 1] = np.sin(robots[:, 2])
        alive = state.robot_alive
        if not alive.all():
            dead = ~alive
            local[dead] = 0.0
            headings[dead] = 0.0
        np.divide(state.robot_wheels.reshape(-1), max_wheel_speed, out=obs[s["robot_wheels"]])
        obs[s["robot_alive"]] = alive
        block = obs[s["obstacles"]].reshape(k, 4)
        block[:] = 0.0
        if k and len(obstacles):
            rel = obstacles[:, :2] - pose[:2]
            gap = np.hypot(rel[:, 0], rel[:, 1]) - obstacles[:, 2]
            nearest = np.argsort(gap, kind="stable")[:k]
            m = len(nearest)
            block[:m, :2] = rel[nearest]
            block[:m, 2] = obstacles[nearest, 2]
            block[:m, 3] = 1.0
        obs[s["time_left"]] = max(0.0, 1.0 - state.time / time_limit)
        return obs.astype(np.float32)

    def get(self, obs: np.ndarray, name: str) -> np.ndarray:
        """The named slice, reshaped per robot or per obstacle where it has several rows."""
        part = np.asarray(obs)[..., self.slices[name]]
        if name in ("robot_offset", "robot_heading", "robot_wheels"):
            return part.reshape(*part.shape[:-1], self.n_robots, 2)
        if name == "obstacles":
            return part.reshape(*part.shape[:-1], self.n_obstacles, 4)
        return part

    def decode(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Every slice by name (see `get`)."""
        return {name: self.get(obs, name) for name in self.slices}
