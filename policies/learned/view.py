"""What an imitation learner reads: the observation in the frame of the initial straight path,
and the subset of its slices a twist-mode learner needs.

The task is symmetric under rotations about the goal: rotating the start, the obstacles and
the team rotates the expert's plan and twist. `mrcap/Transport-v0` observes in world axes;
turning every world-axes vector by minus the bearing of `start_to_goal` (constant over an
episode) puts each episode in a canonical frame whose x axis points from start to goal. A
learner trained there no longer has to learn that symmetry from data.

Frame-free entries (payload-frame offsets, wheel speeds, flags, radii, time) are unchanged;
wheel actions are frame-free, twist actions turn their (vx, vy).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from mrcap_env.observation.layout import OBSTACLE_RADIUS, OBSTACLE_XY, ObservationLayout

_POINT_SLICES = ("payload_to_goal", "payload_heading", "start_to_goal", "start_heading")
"""Slices that are one world-axes 2-vector (or cos/sin pair) each."""


def path_angle(obs: np.ndarray, layout: ObservationLayout) -> np.ndarray:
    """Bearing of the start-to-goal vector [rad], (B,) for observations (B, D)."""
    return layout.angle(obs, "start_to_goal")


def _rotate(xy: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Rotate the (..., 2) vectors by the angle with cosine c and sine s, broadcast over rows."""
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


@functools.cache
def world_vector_columns(layout: ObservationLayout) -> tuple[np.ndarray, np.ndarray]:
    """Columns (x, y) of every world-axes 2-vector of the layout's observation: the point
    slices, the payload's (vx, vy), each robot's heading and each obstacle's offset."""
    sl = layout.slices
    starts = [sl[name].start for name in _POINT_SLICES]
    starts.append(sl["payload_twist"].start)
    starts += range(sl["robot_heading"].start, sl["robot_heading"].stop, 2)
    if layout.n_obstacles:
        block = sl["obstacles"]
        starts += range(block.start + OBSTACLE_XY.start, block.stop, 4)
    x = np.array(starts, dtype=np.intp)
    return x, x + 1


def observation_to_path_frame(obs: np.ndarray, layout: ObservationLayout) -> np.ndarray:
    """Observations (B, D) or (D,) with every world-axes vector in the path frame (turned in
    float64, all vectors in one batched rotation)."""
    obs = np.asarray(obs, dtype=np.float32)
    single = obs.ndim == 1
    batch = obs[None] if single else obs
    theta = path_angle(batch, layout).astype(np.float64)
    c, s = np.cos(-theta)[:, None], np.sin(-theta)[:, None]
    xs, ys = world_vector_columns(layout)
    x, y = batch[:, xs].astype(np.float64), batch[:, ys].astype(np.float64)
    out = batch.copy()
    out[:, xs] = c * x - s * y
    out[:, ys] = s * x + c * y
    return out[0] if single else out


def twist_to_path_frame(
    action: np.ndarray, obs: np.ndarray, layout: ObservationLayout
) -> np.ndarray:
    """World-axes twist actions (B, 3) turned into the path frame of observations (B, D)."""
    return _turn_twist(action, -path_angle(np.atleast_2d(obs), layout))


def twist_from_path_frame(
    action: np.ndarray, obs: np.ndarray, layout: ObservationLayout
) -> np.ndarray:
    """Path-frame twist actions (B, 3) turned back into world axes."""
    return _turn_twist(action, path_angle(np.atleast_2d(obs), layout))


def _turn_twist(action: np.ndarray, angle: np.ndarray) -> np.ndarray:
    action = np.asarray(action, dtype=np.float64)
    single = action.ndim == 1
    batch = action[None] if single else action
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    out = batch.copy()
    out[:, :2] = _rotate(batch[:, None, :2], c, s)[:, 0]
    out = out.astype(np.float32)
    return out[0] if single else out


PAYLOAD_INPUTS = (
    "payload_to_goal",
    "payload_heading",
    "payload_twist",
    "start_to_goal",
    "start_heading",
    "robot_alive",
    "obstacles",
    "time_left",
)
"""The slices a twist-mode learner needs: the expert's twist depends on no robot's heading or
wheels (those only enter its twist-to-wheels reduction, which the env does in twist mode)."""


def input_indices(layout: ObservationLayout, inputs: str | Sequence[str]) -> np.ndarray:
    """Indices of the observation a learner reads: ``"all"``, ``"payload"`` (the slices
    of `PAYLOAD_INPUTS`), or a list of slice names."""
    if isinstance(inputs, str):
        if inputs == "all":
            return np.arange(layout.size)
        if inputs != "payload":
            raise ValueError(f"inputs={inputs!r}: must be 'all', 'payload' or slice names")
        inputs = PAYLOAD_INPUTS
    unknown = sorted(set(inputs) - set(layout.slices))
    if unknown or not inputs:
        raise ValueError(
            f"inputs={list(inputs)!r}: unknown slices {unknown}; known: {list(layout.slices)}"
        )
    return np.concatenate([np.arange(layout.size)[layout.slices[name]] for name in inputs])


class LearnerView:
    """What an imitation learner reads and how its output becomes an env action.

    Args:
        layout: The env's observation layout.
        action_mode: ``"wheels"`` or ``"twist"``.
        frame: ``"world"`` or ``"path"`` (see the module docstring).
        inputs: ``"all"``, ``"payload"`` or slice names (see `input_indices`).
        goal_scales: Append tanh(payload_to_goal / s) for each scale s [m].
        obstacle_features: Append, per obstacle slot, tanh(edge gap / 1 m) and the unit
            vector toward it (zeros for an empty slot): the edge gap is |d| - radius, d the
            obstacle centre relative to the payload centroid.
    """

    def __init__(
        self,
        layout: ObservationLayout,
        action_mode: str,
        frame: str = "world",
        inputs: str | Sequence[str] = "all",
        goal_scales: tuple[float, ...] = (),
        obstacle_features: bool = False,
    ) -> None:
        if frame not in ("world", "path"):
            raise ValueError(f"frame={frame!r}: must be 'world' or 'path'")
        if any(not scale > 0 for scale in goal_scales):
            raise ValueError(f"goal_scales={goal_scales!r}: must be > 0 [m]")
        self.layout = layout
        self.action_mode = action_mode
        self.frame = frame
        self.inputs = inputs if isinstance(inputs, str) else tuple(inputs)
        self.goal_scales = tuple(float(s) for s in goal_scales)
        self.obstacle_features = bool(obstacle_features)
        self.indices = input_indices(layout, inputs)
        plain = frame == "world" and inputs == "all"
        self.identity = plain and not goal_scales and not obstacle_features

    @property
    def size(self) -> int:
        extra = 3 * self.layout.n_obstacles if self.obstacle_features else 0
        return len(self.indices) + 2 * len(self.goal_scales) + extra

    def observe(self, obs: np.ndarray) -> np.ndarray:
        """Env observations (B, D) or (D,) -> learner inputs (B, size) or (size,).

        With `goal_scales`, tanh(payload_to_goal / scale) for each scale [m] is appended:
        the goal offset at the resolutions of the final approach, which a network reading
        metres over a 10 m field resolves poorly.
        """
        if self.identity:
            return np.asarray(obs, dtype=np.float32)
        if self.frame == "path":
            obs = observation_to_path_frame(obs, self.layout)
        obs = np.asarray(obs, dtype=np.float32)
        out = obs if self.inputs == "all" else obs[..., self.indices]
        extra = []
        if self.goal_scales:
            offset = self.layout.get(obs, "payload_to_goal")
            extra += [np.tanh(offset / scale) for scale in self.goal_scales]
        if self.obstacle_features and self.layout.n_obstacles:
            block = self.layout.get(obs, "obstacles")
            xy = block[..., OBSTACLE_XY]
            distance = np.hypot(xy[..., 0], xy[..., 1])
            present = self.layout.flag(obs, "obstacles")[..., None]
            unit = xy / np.maximum(distance, 1e-6)[..., None]
            gap = np.tanh(distance - block[..., OBSTACLE_RADIUS])[..., None]
            features = np.concatenate([gap, unit], axis=-1) * present
            extra.append(features.reshape(*features.shape[:-2], -1))
        if extra:
            out = np.concatenate([out, *extra], axis=-1).astype(np.float32, copy=False)
        return out

    def target(self, actions: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Env actions (expert labels) -> the learner's outputs, for observations `obs`."""
        if self.frame == "path" and self.action_mode == "twist":
            return twist_to_path_frame(actions, obs, self.layout)
        return np.asarray(actions, dtype=np.float32)

    def action(self, output: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """A learner output for one observation -> the env action (clipped to [-1, 1])."""
        if self.frame == "path" and self.action_mode == "twist":
            output = twist_from_path_frame(output, obs, self.layout)
        return np.clip(output, -1.0, 1.0).astype(np.float32)
