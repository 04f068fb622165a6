"""The observation vector: one layout object names every slice, builds and decodes it."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from types import SimpleNamespace
from typing import ClassVar

import numpy as np

from mrcap_env.state import BatchState, WorldState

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


def team_view(state: WorldState) -> SimpleNamespace:
    """The arrays the layouts read of one team's state, as a batch of one (views)."""
    return SimpleNamespace(
        time=np.array([state.time], dtype=float),
        payload_pose=np.asarray(state.payload_pose)[None],
        payload_twist=np.asarray(state.payload_twist)[None],
        robot_poses=np.asarray(state.robot_poses)[None],
        robot_wheels=np.asarray(state.robot_wheels)[None],
        robot_alive=np.asarray(state.robot_alive)[None],
    )


def per_team(value: float | np.ndarray) -> np.ndarray:
    """A number or (B,) values as a float array of at least one dimension."""
    return value if isinstance(value, np.ndarray) else np.array([value], dtype=float)


def nearest_obstacles(
    obstacles: np.ndarray, valid: np.ndarray | None, points: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The up to k obstacles nearest (by edge distance) to each of P points of each team.

    Args:
        obstacles: (B, M, 3) circles x, y, radius [m]; valid: (B, M) real ones (None: all).
        points: (B, P, >=2) positions x, y [m].
        k: Slots per point.

    Returns:
        Offsets (B, P, m, 2) obstacle centre minus point [m] and radii (B, P, m) [m],
        m = min(k, M), nearest first (ties: lower index); and (B, P, m) True where the slot
        holds a real obstacle (None when all do); slots without one hold zeros.
    """
    B, M = obstacles.shape[:2]
    rel = obstacles[:, None, :, :2] - points[:, :, None, :2]
    gap = np.hypot(rel[..., 0], rel[..., 1]) - obstacles[:, None, :, 2]
    if valid is not None:
        gap = np.where(valid[:, None], gap, np.inf)
    rows = np.argsort(gap, axis=2, kind="stable")[..., :k]
    if B > 1:
        rows = rows + (M * np.arange(B)).reshape(B, 1, 1)
    # One flat gather (cheaper than take_along_axis for small batches).
    chosen = obstacles.reshape(-1, 3)[rows]
    rel, radius = chosen[..., :2] - points[:, :, None, :2], chosen[..., 2]
    if valid is None:
        return rel, radius, None
    present = valid.reshape(-1)[rows]
    rel[~present] = 0.0
    radius[~present] = 0.0
    return rel, radius, present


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
        """One team's observation (D,) float32: `build_batch` of a batch of one."""
        return self.build_batch(
            team_view(state), np.asarray(start)[None], np.asarray(goal)[None],
            np.asarray(obstacles, dtype=float).reshape(1, -1, 3), max_wheel_speed, time_limit,
        )[0]  # fmt: skip

    def build_batch(
        self,
        state: BatchState,
        start: np.ndarray,
        goal: np.ndarray,
        obstacles: np.ndarray,
        max_wheel_speed: float | np.ndarray,
        time_limit: float | np.ndarray,
        obstacle_valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """Every team's observation (B, D) float32 from stacked states and episode layouts.

        Args:
            state: The teams' states (`BatchState`, or any object with its (B, ...) arrays).
            start, goal: (B, 3) start and goal poses [m, m, rad].
            obstacles: (B, M, 3) obstacle circles x, y, radius [m], padded where teams differ.
            max_wheel_speed, time_limit: Wheel speed limit [rad/s] and time limit [s], a number
                or one per team (B,).
            obstacle_valid: (B, M) True where `obstacles` holds a real obstacle; None: all.

        Called at every env step, so it writes into one zeroed buffer through views.
        """
        s = self.slices
        n, k = self.n_robots, self.n_obstacles
        pose = state.payload_pose
        B = len(pose)
        obs = np.zeros((B, self.size))
        obs[:, s["payload_to_goal"]] = goal[:, :2] - pose[:, :2]
        cos_sin = obs[:, s["payload_heading"]]
        c, si = np.cos(pose[:, 2:], out=cos_sin[:, :1]), np.sin(pose[:, 2:], out=cos_sin[:, 1:])
        obs[:, s["payload_twist"]] = state.payload_twist
        obs[:, s["start_to_goal"]] = goal[:, :2] - start[:, :2]
        start_heading = obs[:, s["start_heading"]]
        np.cos(start[:, 2:], out=start_heading[:, :1])
        np.sin(start[:, 2:], out=start_heading[:, 1:])
        robots = state.robot_poses
        dx, dy = robots[..., 0] - pose[:, :1], robots[..., 1] - pose[:, 1:2]
        local = obs[:, s["robot_offset"]].reshape(B, n, 2)
        local[..., 0] = c * dx + si * dy
        local[..., 1] = -si * dx + c * dy
        headings = obs[:, s["robot_heading"]].reshape(B, n, 2)
        headings[..., 0] = np.cos(robots[..., 2])
        headings[..., 1] = np.sin(robots[..., 2])
        alive = state.robot_alive
        if not alive.all():
            dead = ~alive
            local[dead] = 0.0
            headings[dead] = 0.0
        limit = per_team(max_wheel_speed)[:, None]
        np.divide(state.robot_wheels.reshape(B, 2 * n), limit, out=obs[:, s["robot_wheels"]])
        obs[:, s["robot_alive"]] = alive
        if k and obstacles.shape[1]:
            block = obs[:, s["obstacles"]].reshape(B, k, 4)
            rel, radius, present = nearest_obstacles(obstacles, obstacle_valid, pose[:, None], k)
            m = rel.shape[-2]
            block[:, :m, OBSTACLE_XY] = rel[:, 0]
            block[:, :m, OBSTACLE_RADIUS] = radius[:, 0]
            block[:, :m, OBSTACLE_PRESENT] = 1.0 if present is None else present[:, 0]
        time_left = obs[:, s["time_left"]]
        np.maximum(0.0, 1.0 - state.time[:, None] / per_team(time_limit)[:, None], out=time_left)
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
