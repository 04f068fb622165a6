"""The observation vector: one layout object names every slice, builds and decodes it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from mrcap_env.state import WorldState

FLAG_THRESHOLD = 0.5
"""A 0/1 flag entry reads as set above this."""

OBSTACLE_XY = slice(0, 2)
"""Columns of an obstacle row (`get(obs, "obstacles")[..., j, :]`): offset dx, dy [m]."""
OBSTACLE_RADIUS = 2
"""Column of an obstacle row: radius [m]."""
OBSTACLE_PRESENT = 3
"""Column of an obstacle row: 1 if the slot holds an obstacle."""


def consecutive_slices(sizes: dict[str, int]) -> dict[str, slice]:
    """Name -> slice of a flat vector holding blocks of the given sizes in order."""
    out, start = {}, 0
    for name, size in sizes.items():
        out[name] = slice(start, start + size)
        start += size
    return out


class SliceDecoding:
    """Decoding shared by the observation layouts; each names its `VECTORS` and `FLAGS`.

    Every helper computes in the dtype of `obs` and broadcasts over leading (batch) axes.
    """

    VECTORS: ClassVar[tuple[str, ...]] = ()
    """Slices whose rows are 2-vectors (offsets, or cos/sin pairs), which `angle` reads."""
    FLAGS: ClassVar[dict[str, int | None]] = {}
    """Slices holding 0/1 flags, which `flag` reads, and the flag's column in a row (None: the
    slice is all flags)."""

    def get(self, obs: np.ndarray, name: str) -> np.ndarray:
        raise NotImplementedError

    def angle(self, obs: np.ndarray, name: str) -> np.ndarray:
        """Angle [rad] in [-pi, pi] of each 2-vector of a `VECTORS` slice: the heading of a
        cos/sin pair, the bearing of an offset. (...,), or one per row (..., I)."""
        if name not in self.VECTORS:
            raise ValueError(f"angle of {name!r}: not a slice of 2-vectors {self.VECTORS}")
        part = self.get(obs, name)
        return np.arctan2(part[..., 1], part[..., 0])

    def flag(self, obs: np.ndarray, name: str) -> np.ndarray:
        """Boolean flags of a `FLAGS` slice, one per robot or slot (..., n); (...,) for a
        single flag."""
        if name not in self.FLAGS:
            raise ValueError(f"flag of {name!r}: not a flag slice {tuple(self.FLAGS)}")
        part = self.get(obs, name)
        column = self.FLAGS[name]
        if column is not None:
            part = part[..., column]
        return part > FLAG_THRESHOLD

    def time_left(self, obs: np.ndarray) -> np.ndarray:
        """Fraction of the time limit still left, (...,)."""
        return self.get(obs, "time_left")[..., 0]

    def elapsed_time(self, obs: np.ndarray, time_limit: float) -> np.ndarray:
        """Sim time since the episode began [s], (...,), given the scenario's time limit [s]."""
        return (1.0 - self.time_left(obs)) * time_limit


@dataclass(frozen=True)
class ObservationLayout(SliceDecoding):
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

    VECTORS: ClassVar[tuple[str, ...]] = (
        "payload_to_goal",
        "payload_heading",
        "start_to_goal",
        "start_heading",
        "robot_offset",
        "robot_heading",
    )
    FLAGS: ClassVar[dict[str, int | None]] = {
        "robot_alive": None,
        "obstacles": OBSTACLE_PRESENT,
    }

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
            block[:m, OBSTACLE_XY] = rel[nearest]
            block[:m, OBSTACLE_RADIUS] = obstacles[nearest, 2]
            block[:m, OBSTACLE_PRESENT] = 1.0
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

    def heading(self, obs: np.ndarray) -> np.ndarray:
        """Payload heading [rad], (...,)."""
        return self.angle(obs, "payload_heading")

    def payload_position(self, obs: np.ndarray) -> np.ndarray:
        """Payload centroid (..., 2) [m] in the goal frame (origin at the goal, world axes)."""
        return -self.get(obs, "payload_to_goal")

    def start_position(self, obs: np.ndarray) -> np.ndarray:
        """Start of the initial straight path (..., 2) [m] in the goal frame."""
        return -self.get(obs, "start_to_goal")

    def obstacle_circles(self, obs: np.ndarray) -> np.ndarray:
        """The observed obstacles of one observation (D,) as rows x, y, radius [m], (M, 3),
        in the goal frame; empty slots left out."""
        block = self.get(obs, "obstacles")
        present = self.flag(obs, "obstacles")
        return np.column_stack(
            [
                self.payload_position(obs) + block[present, OBSTACLE_XY],
                block[present, OBSTACLE_RADIUS],
            ]
        )
