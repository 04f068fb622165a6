"""Per-robot local observations for the multi-agent env: one layout object names every slice.

Pure NumPy (no physics): policies may import it to decode a robot's view or to name agents.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from types import SimpleNamespace
from typing import ClassVar

import numpy as np

from mrcap_env.observation.layout import (
    OBSTACLE_PRESENT,
    OBSTACLE_RADIUS,
    OBSTACLE_XY,
    ObservationLayout,
    SliceDecoding,
    consecutive_slices,
    nearest_obstacles,
    per_team,
    team_view,
)
from mrcap_env.state import BatchState, WorldState

NEIGHBOUR_XY = slice(0, 2)
"""Columns of a neighbour row (`get(obs, "neighbours")[..., j, :]`): offset dx, dy [m]."""
NEIGHBOUR_ALIVE = 2
"""Column of a neighbour row: 1 if the neighbour is attached and powered."""

AGENT_PREFIX = "robot_"
"""Agent `i` of the multi-agent env is named `f"{AGENT_PREFIX}{i}"`, for robot index `i`."""


def agent_names(n_robots: int) -> list[str]:
    """`["robot_0", ..., "robot_{I-1}"]`, in robot index order."""
    return [f"{AGENT_PREFIX}{i}" for i in range(n_robots)]


def agent_index(agent: str, n_robots: int) -> int:
    """Robot index of an agent name; ValueError if it names no robot of a team of `n_robots`."""
    ok = isinstance(agent, str) and agent.startswith(AGENT_PREFIX)
    suffix = agent[len(AGENT_PREFIX) :] if ok else ""
    if not (suffix.isdigit() and str(int(suffix)) == suffix and int(suffix) < n_robots):
        raise ValueError(
            f"unknown agent {agent!r}: agents are {AGENT_PREFIX}0 ... {AGENT_PREFIX}{n_robots - 1}"
        )
    return int(suffix)


@dataclass(frozen=True)
class AgentObservationLayout(SliceDecoding):
    """Fixed-shape float32 local observation of each of I robots, with K obstacle slots.

    Every vector is in the observing robot's own frame (x forward, y to its left); angles are
    relative to its heading. A robot sees the payload, the goal relative to the payload, its
    own wheels, its teammates and the obstacles nearest to itself, but not the start or the
    absolute heading.

    | slice            | size    | meaning                                                   |
    |------------------|---------|-----------------------------------------------------------|
    | `payload_offset` | 2       | payload centroid minus the robot's centre [m]             |
    | `payload_heading`| 2       | cos, sin of the payload heading minus the robot's heading |
    | `payload_to_goal`| 2       | goal minus payload centroid [m]                           |
    | `payload_twist`  | 3       | payload vx, vy [m/s], yaw rate [rad/s]                    |
    | `wheels`         | 2       | own measured left/right wheel speeds / limit (about +-1)  |
    | `alive`          | 1       | 1 while the robot is attached and powered, else 0         |
    | `neighbours`     | 3 (I-1) | robots i+1, i+2, ... (mod I): dx, dy [m], 1 if alive      |
    | `obstacles`      | 4 K     | nearest ones (by edge distance): dx, dy, radius [m], 1 if there |
    | `time_left`      | 1       | fraction of the time limit still left                     |

    The pose of the robot relative to the payload is `payload_offset` and `payload_heading`
    (its offset in the payload frame is minus `payload_offset` rotated by that angle). A
    neighbour that has been detached reads 0, 0, 0; a detached robot's own observation (given
    once, on the step it fails) is all zeros but `time_left`. The cyclic neighbour order gives
    every robot the same structure, so one shared policy can drive them all.
    """

    n_robots: int
    n_obstacles: int

    VECTORS: ClassVar[tuple[str, ...]] = ("payload_offset", "payload_heading", "payload_to_goal")
    FLAGS: ClassVar[dict[str, int | None]] = {
        "alive": 0,
        "neighbours": NEIGHBOUR_ALIVE,
        "obstacles": OBSTACLE_PRESENT,
    }

    @cached_property
    def slices(self) -> dict[str, slice]:
        """Name -> slice of the flat vector."""
        sizes = {
            "payload_offset": 2, "payload_heading": 2, "payload_to_goal": 2, "payload_twist": 3,
            "wheels": 2, "alive": 1, "neighbours": 3 * (self.n_robots - 1),
            "obstacles": 4 * self.n_obstacles, "time_left": 1,
        }  # fmt: skip
        return consecutive_slices(sizes)

    @property
    def size(self) -> int:
        """Length of the flat vector."""
        return self.slices["time_left"].stop

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 bounds: +-1e4 for lengths and speeds, tight for the rest."""
        low = np.full(self.size, -1e4, dtype=np.float32)
        high = np.full(self.size, 1e4, dtype=np.float32)
        s = self.slices
        low[s["payload_heading"]], high[s["payload_heading"]] = -1.0, 1.0
        for name in ("alive", "time_left"):
            low[s[name]], high[s[name]] = 0.0, 1.0
        flags = np.arange(s["neighbours"].start + NEIGHBOUR_ALIVE, s["neighbours"].stop, 3)
        obstacle_flags = np.arange(s["obstacles"].start + OBSTACLE_PRESENT, s["obstacles"].stop, 4)
        flags = np.concatenate([flags, obstacle_flags])
        low[flags], high[flags] = 0.0, 1.0
        return low, high

    def build(
        self,
        state: WorldState,
        goal: np.ndarray,
        obstacles: np.ndarray,
        max_wheel_speed: float,
        time_limit: float,
    ) -> np.ndarray:
        """Every robot's observation, (I, D) float32: `build_batch` of a batch of one."""
        return self.build_batch(
            team_view(state), np.asarray(goal)[None],
            np.asarray(obstacles, dtype=float).reshape(1, -1, 3), max_wheel_speed, time_limit,
        )[0]  # fmt: skip

    def build_batch(
        self,
        state: BatchState,
        goal: np.ndarray,
        obstacles: np.ndarray,
        max_wheel_speed: float | np.ndarray,
        time_limit: float | np.ndarray,
        obstacle_valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """Every robot's observation of every team, (B, I, D) float32.

        Args as `ObservationLayout.build_batch` (no start). All world-axes vectors are
        gathered in one (B, I, V, 2) array and rotated at once.
        """
        n, k, s = self.n_robots, self.n_obstacles, self.slices
        attached = np.isfinite(state.robot_poses).all(axis=2)
        poses = np.where(attached[..., None], state.robot_poses, 0.0)
        xy, heading = poses[..., :2], poses[..., 2]
        payload = state.payload_pose
        B = len(payload)
        # Row i lists robots i+1, i+2, ... (mod I).
        others = (np.arange(n)[:, None] + np.arange(1, n)[None, :]) % n
        m = min(k, obstacles.shape[1])
        vectors = np.empty((B, n, 3 + (n - 1) + m, 2))
        vectors[:, :, 0] = payload[:, None, :2] - xy
        vectors[:, :, 1] = (goal[:, :2] - payload[:, :2])[:, None]
        vectors[:, :, 2] = state.payload_twist[:, None, :2]
        vectors[:, :, 3 : n + 2] = (xy[:, others] - xy[:, :, None]) * attached[:, others][..., None]
        if m:
            rel, radius, present = nearest_obstacles(obstacles, obstacle_valid, xy, k)
            vectors[:, :, n + 2 :] = rel
        cos, sin = np.cos(heading)[..., None], np.sin(heading)[..., None]
        x, y = vectors[..., 0], vectors[..., 1]
        local = np.stack([cos * x + sin * y, -sin * x + cos * y], axis=-1)

        obs = np.zeros((B, n, self.size))
        obs[..., s["payload_offset"]] = local[:, :, 0]
        relative = payload[:, None, 2] - heading
        obs[..., s["payload_heading"]] = np.stack([np.cos(relative), np.sin(relative)], -1)
        obs[..., s["payload_to_goal"]] = local[:, :, 1]
        twist = obs[..., s["payload_twist"]]
        twist[..., :2], twist[..., 2] = local[:, :, 2], state.payload_twist[:, None, 2]
        limit = per_team(max_wheel_speed)[:, None, None]
        obs[..., s["wheels"]] = state.robot_wheels / limit
        obs[..., s["alive"]] = state.robot_alive[..., None]
        neighbours = obs[..., s["neighbours"]].reshape(B, n, n - 1, 3)
        neighbours[..., NEIGHBOUR_XY] = local[:, :, 3 : n + 2]
        neighbours[..., NEIGHBOUR_ALIVE] = state.robot_alive[:, others]
        if m:
            block = obs[..., s["obstacles"]].reshape(B, n, k, 4)
            block[:, :, :m, OBSTACLE_XY] = local[:, :, n + 2 :]
            block[:, :, :m, OBSTACLE_RADIUS] = radius
            block[:, :, :m, OBSTACLE_PRESENT] = 1.0
            if present is not None:  # padding: no obstacle in this slot (and no -0.0)
                block[:, :, :m][~present] = 0.0
        obs[~attached, : s["time_left"].start] = 0.0
        left = np.maximum(0.0, 1.0 - state.time / per_team(time_limit))
        obs[..., s["time_left"]] = left[:, None, None]
        return obs.astype(np.float32)

    def from_global(
        self,
        obs: np.ndarray,
        max_wheel_speed: float | np.ndarray,
        time_limit: float | np.ndarray,
    ) -> np.ndarray:
        """Every robot's observation (B, I, D) rebuilt from the centralised observations
        (B, D_global) of `mrcap/Transport-v0` (`ObservationLayout` of the same I and K).

        This is what a robot of the multi-agent env sees, with the goal at the origin (local
        observations hold only differences), exactly while every obstacle fits in the K slots
        and no robot stays attached unpowered (the global observation zeroes its pose). It
        lets a decentralised policy run on the centralised env and its batched world.
        """
        layout = ObservationLayout(self.n_robots, self.n_obstacles)
        obs = np.asarray(obs, dtype=np.float64)
        position = layout.payload_position(obs)
        heading = layout.heading(obs)
        c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
        offsets = layout.get(obs, "robot_offset")
        alive = layout.flag(obs, "robot_alive")
        poses = np.empty((*alive.shape, 3))
        poses[..., 0] = position[:, None, 0] + c * offsets[..., 0] - s * offsets[..., 1]
        poses[..., 1] = position[:, None, 1] + s * offsets[..., 0] + c * offsets[..., 1]
        poses[..., 2] = layout.angle(obs, "robot_heading")
        poses[~alive] = np.nan  # detached: the global observation zeroes them
        wheel_limit = per_team(max_wheel_speed)
        state = SimpleNamespace(
            robot_poses=poses,
            payload_pose=np.concatenate([position, heading[:, None]], axis=1),
            payload_twist=layout.get(obs, "payload_twist"),
            robot_wheels=layout.get(obs, "robot_wheels") * wheel_limit[:, None, None],
            robot_alive=alive,
            time=layout.elapsed_time(obs, per_team(time_limit)),
        )
        block = layout.get(obs, "obstacles")
        circles = np.concatenate(
            [position[:, None] + block[..., OBSTACLE_XY], block[..., OBSTACLE_RADIUS, None]], -1
        )
        goal = np.zeros((len(obs), 3))
        valid = layout.flag(obs, "obstacles")
        return self.build_batch(state, goal, circles, max_wheel_speed, time_limit, valid)

    def get(self, obs: np.ndarray, name: str) -> np.ndarray:
        """The named slice, reshaped per neighbour or per obstacle where it has several rows."""
        part = np.asarray(obs)[..., self.slices[name]]
        if name == "neighbours":
            return part.reshape(*part.shape[:-1], self.n_robots - 1, 3)
        if name == "obstacles":
            return part.reshape(*part.shape[:-1], self.n_obstacles, 4)
        return part

    def decode(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Every slice by name (see `get`)."""
        return {name: self.get(obs, name) for name in self.slices}
