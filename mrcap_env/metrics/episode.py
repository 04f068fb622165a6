"""The summary of one episode: `EpisodeTrace` in, `summarize_episode` out, aggregated over
episodes by `summarize_many`.

What each key of the summary means, and its unit, is in `mrcap_env.metrics.spec.METRICS`
(group ``episode``); the functions computing them are in `mrcap_env.metrics.measures` and
are re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrcap_env.metrics.checks import FloatArray, as_array, check_shape, nonempty, obstacle_xy
from mrcap_env.metrics.measures import (
    CENTROID_ROTATION_THRESHOLD_RAD,
    ROTATION_THRESHOLD_DEG,
    SYSTEM_RADIUS_M,
    average_deviation_from_path,
    average_deviation_indexed,
    collision_flags,
    count_contacts,
    distance_to_goal,
    formation_rotations,
    max_inter_robot_error,
    mean_lateral_slip,
    min_clearance,
    min_obstacle_distance,
    paper_collision,
    path_collision,
    path_collision_flags,
    path_length,
    path_obstacle_distance,
    peak_joint_force,
    time_to_goal,
)
from mrcap_env.metrics.spec import group_keys

__all__ = [
    "CENTROID_ROTATION_THRESHOLD_RAD",
    "ROTATION_THRESHOLD_DEG",
    "SUMMARY_KEYS",
    "SYSTEM_RADIUS_M",
    "average_deviation_from_path",
    "average_deviation_indexed",
    "collision_flags",
    "count_contacts",
    "distance_to_goal",
    "EpisodeTrace",
    "formation_rotations",
    "max_inter_robot_error",
    "mean_lateral_slip",
    "min_clearance",
    "min_obstacle_distance",
    "paper_collision",
    "path_collision",
    "path_collision_flags",
    "path_length",
    "path_obstacle_distance",
    "peak_joint_force",
    "summarize_episode",
    "summarize_many",
    "time_to_goal",
]

SUMMARY_KEYS: tuple[str, ...] = group_keys("episode")
"""Keys of `summarize_episode`, in this order (the ``episode`` group of `spec.METRICS`)."""


# --------------------------------------------------------------------------- episode summary


@dataclass(frozen=True, kw_only=True)
class EpisodeTrace:
    """One episode's recorded trace, the input of `summarize_episode`.

    Arrays are converted to float64 (bool for masks) and their shapes checked on creation;
    a ValueError names the offending field. T is the number of samples, I of robots.

    Attributes:
        times: (T,) sample times, s, non-decreasing.
        centroid_xy: (T, 2) payload/formation centroid positions, m.
        centroid_heading: (T,) centroid headings, rad.
        robot_xy: (T, I, 2) robot positions, m.
        start_xy: (2,) start of the straight reference path, m.
        goal_xy: (2,) goal position, m.
        goal_tolerance: Distance at which the goal counts as reached, m.
        success: The environment's verdict for the episode.
        optimization_time_s: Total solver wall-clock time over the episode, s (NaN: none).
        alive: (T, I) bool, robots present; None means all alive.
        reference_xy: (T, 2) indexed reference (kinematic runs); None uses the path deviation.
        obstacles: (M, 2) or (M, 3) obstacle rows (x, y[, radius]), m; None means none.
        clearance: (T,) minimum surface clearance, m; None means not measured.
        contacts: (T,) or (T, K) contact flags; None applies the kinematic world's check to
            the centroid's path, each sample with the segment that reached it
            (`path_collision_flags`).
        joint_force: (T, I) joint force magnitudes, N; None means not measured. Entries of
            dead robots (per `alive`) are ignored.
        lateral_speed: (T, I) robot lateral speeds, m/s; None means not measured. Entries of
            dead robots are ignored.
    """

    times: FloatArray
    centroid_xy: FloatArray
    centroid_heading: FloatArray
    robot_xy: FloatArray
    start_xy: FloatArray
    goal_xy: FloatArray
    goal_tolerance: float
    success: bool
    optimization_time_s: float = math.nan
    alive: NDArray[np.bool_] | None = None
    reference_xy: FloatArray | None = None
    obstacles: FloatArray | None = None
    clearance: FloatArray | None = None
    contacts: NDArray[np.bool_] | None = None
    joint_force: FloatArray | None = None
    lateral_speed: FloatArray | None = None

    def __post_init__(self) -> None:
        times = as_array("times", self.times, (None,))
        nonempty("times", times)
        if np.any(np.diff(times) < 0):
            raise ValueError("times must be non-decreasing")
        n = len(times)
        robot_xy = as_array("robot_xy", self.robot_xy, (n, None, 2))
        n_robots = robot_xy.shape[1]
        fields: dict[str, Any] = {
            "times": times,
            "centroid_xy": as_array("centroid_xy", self.centroid_xy, (n, 2)),
            "centroid_heading": as_array("centroid_heading", self.centroid_heading, (n,)),
            "robot_xy": robot_xy,
            "start_xy": as_array("start_xy", self.start_xy, (2,)),
            "goal_xy": as_array("goal_xy", self.goal_xy, (2,)),
            "obstacles": _obstacle_rows(self.obstacles),
            "alive": _mask("alive", self.alive, [(n, n_robots)]),
            "contacts": _mask("contacts", self.contacts, [(n,), (n, None)]),
        }
        optional = {
            "reference_xy": (n, 2),
            "clearance": (n,),
            "joint_force": (n, n_robots),
            "lateral_speed": (n, n_robots),
        }
        for name, shape in optional.items():
            value = getattr(self, name)
            fields[name] = None if value is None else as_array(name, value, shape)
        if not self.goal_tolerance >= 0.0:
            raise ValueError(f"goal_tolerance must be >= 0 m, got {self.goal_tolerance}")
        opt_time = float(self.optimization_time_s)
        if not (math.isnan(opt_time) or opt_time >= 0.0):
            raise ValueError(f"optimization_time_s must be >= 0 s or NaN, got {opt_time}")
        if not isinstance(self.success, (bool, np.bool_)):
            raise ValueError(f"success must be a bool, got {self.success!r}")
        fields["success"] = bool(self.success)
        fields["goal_tolerance"] = float(self.goal_tolerance)
        fields["optimization_time_s"] = opt_time
        for name, value in fields.items():
            object.__setattr__(self, name, value)


def _mask(
    name: str, value: ArrayLike | None, shapes: Sequence[Sequence[int | None]]
) -> NDArray[np.bool_] | None:
    """Returns `value` as a bool array matching one of `shapes` (None passes through)."""
    if value is None:
        return None
    mask = np.asarray(value, dtype=bool)
    check_shape(name, mask, shapes)
    return mask


def _obstacle_rows(obstacles: ArrayLike | None) -> FloatArray:
    """Obstacle rows as float64 (M, 2) or (M, 3); None or empty becomes (0, 3)."""
    if obstacles is None or np.size(obstacles) == 0:
        return np.empty((0, 3))
    obstacle_xy(obstacles)
    return np.asarray(obstacles, dtype=np.float64)


def summarize_episode(trace: EpisodeTrace) -> dict[str, bool | int | float]:
    """All episode metrics as a flat dict of Python scalars with keys `SUMMARY_KEYS`.

    Values are plain bool/int/float, so `json.dumps` works; NaN means "never" or "not
    measured" (Python's json writes it as `NaN`).

    Args:
        trace: The validated episode trace.

    Returns:
        Metric name → value; `spec.METRICS` gives the definition and unit of each.
    """
    if trace.reference_xy is not None:
        deviation = average_deviation_indexed(trace.centroid_xy, trace.reference_xy)
    else:
        deviation = average_deviation_from_path(trace.centroid_xy, trace.start_xy, trace.goal_xy)
    distances = np.linalg.norm(trace.centroid_xy - trace.goal_xy, axis=1)
    if trace.contacts is not None:
        contacts = trace.contacts
    else:
        contacts = path_collision_flags(trace.centroid_xy, trace.obstacles)
    return {
        "success": bool(trace.success),
        "distance_to_goal_m": distance_to_goal(trace.centroid_xy[-1], trace.goal_xy),
        "avg_deviation_m": deviation,
        "max_inter_robot_error_m": max_inter_robot_error(trace.robot_xy, trace.alive),
        "path_length_m": path_length(trace.centroid_xy),
        "optimization_time_s": float(trace.optimization_time_s),
        "time_to_goal_s": time_to_goal(trace.times, distances, trace.goal_tolerance),
        "collisions": count_contacts(contacts),
        "min_clearance_m": _nan_if_none(min_clearance, trace.clearance),
        "peak_joint_force_n": _nan_if_none(peak_joint_force, _alive_only(trace, "joint_force")),
        "mean_lateral_slip_mps": _nan_if_none(
            mean_lateral_slip, _alive_only(trace, "lateral_speed")
        ),
    }


def _alive_only(trace: EpisodeTrace, name: str) -> FloatArray | None:
    """The (T, I) field `name` with dead robots' entries set to NaN."""
    value = getattr(trace, name)
    if value is None or trace.alive is None:
        return value
    return np.where(trace.alive, value, np.nan)


def _nan_if_none(metric: Callable[[FloatArray], float], value: FloatArray | None) -> float:
    return math.nan if value is None else metric(value)


def summarize_many(
    records: Sequence[dict[str, bool | int | float]],
) -> dict[str, dict[str, float]]:
    """Aggregates `summarize_episode` records over episodes.

    For `success`: {"rate", "n"}. For every other key: {"mean", "std", "median", "min",
    "max", "n"}, with std the population std (ddof = 0), computed over the episodes whose
    value is not NaN ("never" / "not measured"); n counts them, and all stats are NaN if
    n = 0. Infinite values (e.g. no obstacles) are kept.

    Args:
        records: Non-empty list of dicts sharing the same keys.

    Returns:
        Key → statistic name → value (Python floats; n is an int).
    """
    if len(records) == 0:
        raise ValueError("records must contain at least one episode")
    keys = list(records[0])
    for index, record in enumerate(records):
        if set(record) != set(keys):
            raise ValueError(f"records[{index}] has keys {sorted(record)}, expected {sorted(keys)}")
    out: dict[str, dict[str, float]] = {}
    for key in keys:
        values = np.array([np.nan if r[key] is None else r[key] for r in records], dtype=float)
        if key == "success":
            out[key] = {"rate": float(np.mean(values)), "n": len(values)}
            continue
        kept = values[~np.isnan(values)]
        if kept.size == 0:
            stats = dict.fromkeys(("mean", "std", "median", "min", "max"), math.nan)
        else:
            with np.errstate(invalid="ignore"):
                stats = {
                    "mean": float(np.mean(kept)),
                    "std": float(np.std(kept)),
                    "median": float(np.median(kept)),
                    "min": float(np.min(kept)),
                    "max": float(np.max(kept)),
                }
        out[key] = {**stats, "n": int(kept.size)}
    return out
