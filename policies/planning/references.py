"""Reference shapes for the centroid planner: the authors' GUI paths besides the straight line.

Each shape is a polyline from the start to the goal, resampled to N + 1 poses evenly spaced
by arc length, so the reference velocities u_ref = Δr / T are of constant magnitude.

| shape | path |
|---|---|
| ``sine`` | a sine wave about the straight start-goal line: offset a·sin(2π n t), t ∈ [0, 1], to the left of the direction of travel; a = `SINE_AMPLITUDE_M`, n = `SINE_PERIODS` |
| ``circle`` | the half circle whose diameter is the start-goal line, on the left of the direction of travel (extent: half the start-goal distance); start == goal: a full circle of radius `CIRCLE_RADIUS_M` through the start, centred `CIRCLE_RADIUS_M` above it (+y), back to the start |
"""  # noqa: E501

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrcap_env.errors import did_you_mean
from mrcap_env.scenario.corridor import resample

FloatArray = NDArray[np.float64]
Shape = Literal["sine", "circle"]
SHAPES: tuple[str, ...] = ("sine", "circle")

SINE_AMPLITUDE_M = 0.5
"""Amplitude a of the sine reference [m]."""
SINE_PERIODS = 1.0
"""Number of periods n of the sine reference between start and goal."""
CIRCLE_RADIUS_M = 0.5
"""Radius of the full-circle reference when start == goal [m]."""
_DENSE = 512
"""Points of the dense polyline that is resampled by arc length."""


def _ends(start_xy: ArrayLike, goal_xy: ArrayLike) -> tuple[FloatArray, FloatArray]:
    return np.asarray(start_xy, dtype=float)[:2], np.asarray(goal_xy, dtype=float)[:2]


def sine_path(
    start_xy: ArrayLike,
    goal_xy: ArrayLike,
    n_points: int,
    *,
    amplitude: float = SINE_AMPLITUDE_M,
    periods: float = SINE_PERIODS,
) -> FloatArray:
    """`n_points` poses (n_points, 2) [m] of a sine wave about the start-goal line.

    Start == goal has no line to wave about: every pose is the start.
    """
    start, goal = _ends(start_xy, goal_xy)
    chord = goal - start
    length = float(np.hypot(*chord))
    if length <= 0.0:
        return np.repeat(start[None], n_points, axis=0)
    normal = np.array([-chord[1], chord[0]]) / length
    t = np.linspace(0.0, 1.0, _DENSE)[:, None]
    dense = start + t * chord + amplitude * np.sin(2.0 * np.pi * periods * t) * normal
    dense[-1] = goal
    return resample(dense, n_points)


def circle_path(
    start_xy: ArrayLike, goal_xy: ArrayLike, n_points: int, *, radius: float = CIRCLE_RADIUS_M
) -> FloatArray:
    """`n_points` poses (n_points, 2) [m] of a half circle on the start-goal diameter (left of
    travel), or of a full circle of `radius` through the start, centred above it, if start ==
    goal."""
    start, goal = _ends(start_xy, goal_xy)
    chord = goal - start
    if float(np.hypot(*chord)) <= 0.0:
        centre = start + np.array([0.0, radius])
        angle = -np.pi / 2 + np.linspace(0.0, 2.0 * np.pi, _DENSE)
        dense = centre + radius * np.column_stack([np.cos(angle), np.sin(angle)])
        dense[0] = dense[-1] = start
    else:
        centre = (start + goal) / 2.0
        half = start - centre
        angle = np.linspace(0.0, -np.pi, _DENSE)  # clockwise from the start: left of travel
        c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
        dense = centre + c * half + s * np.array([-half[1], half[0]])
        dense[0], dense[-1] = start, goal
    return resample(dense, n_points)


def shaped_reference(
    shape: str, start_xy: ArrayLike, goal_xy: ArrayLike, N: int, Ts: float
) -> tuple[FloatArray, FloatArray]:
    """Reference ``ref_xy`` (N+1, 2) [m] of `shape` and its velocities ``u_ref`` (N, 2) [m/s].

    Raises:
        ValueError: `shape` is not one of `SHAPES`.
    """
    if shape == "sine":
        ref = sine_path(start_xy, goal_xy, N + 1)
    elif shape == "circle":
        ref = circle_path(start_xy, goal_xy, N + 1)
    else:
        raise ValueError(f"reference shape {shape!r} unknown{did_you_mean(shape, SHAPES)}")
    return ref, np.diff(ref, axis=0) / Ts


__all__ = [
    "CIRCLE_RADIUS_M",
    "SHAPES",
    "SINE_AMPLITUDE_M",
    "SINE_PERIODS",
    "Shape",
    "circle_path",
    "shaped_reference",
    "sine_path",
]
