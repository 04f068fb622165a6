"""Episode metrics for cooperative transport, defined once for every policy and benchmark.

All functions are pure, take NumPy arrays in SI units (m, s, N, rad) and return Python
scalars. The paper's metrics are computed as the authors' code computes them (its
`Metrics.h`); the inter-robot error, which that code lacks, is reconstructed from the paper's
definition (docs/design-notes.md, "Metrics"); the physics metrics (clearance, contacts, joint
force, lateral slip) are this toolkit's own.

| key of `summarize_episode`  | unit | definition                                          |
|-----------------------------|------|-----------------------------------------------------|
| `success`                   | —    | caller's verdict (`EpisodeTrace.success`)           |
| `distance_to_goal_m`        | m    | `distance_to_goal` of the last centroid sample      |
| `avg_deviation_m`           | m    | `average_deviation_indexed` with a reference, else  |
|                             |      | `average_deviation_from_path`                       |
| `max_inter_robot_error_m`   | m    | `max_inter_robot_error`                             |
| `path_length_m`             | m    | `path_length` of the centroid                       |
| `optimization_time_s`       | s    | total solver wall-clock time, as given              |
| `time_to_goal_s`            | s    | `time_to_goal` (NaN: never)                         |
| `collisions`                | —    | `count_contacts` of the contacts, or of the paper's |
|                             |      | per-sample check (`collision_flags`) if none given  |
| `min_clearance_m`           | m    | `min_clearance` (NaN: not measured)                 |
| `peak_joint_force_n`        | N    | `peak_joint_force` (NaN: not measured)              |
| `mean_lateral_slip_mps`     | m/s  | `mean_lateral_slip` (NaN: not measured)             |
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CENTROID_ROTATION_THRESHOLD_RAD",
    "ROTATION_THRESHOLD_DEG",
    "SUMMARY_KEYS",
    "SYSTEM_RADIUS_M",
    "EpisodeTrace",
    "average_deviation_from_path",
    "average_deviation_indexed",
    "collision_flags",
    "count_contacts",
    "distance_to_goal",
    "formation_rotations",
    "max_inter_robot_error",
    "mean_lateral_slip",
    "min_clearance",
    "min_obstacle_distance",
    "paper_collision",
    "path_length",
    "peak_joint_force",
    "summarize_episode",
    "summarize_many",
    "time_to_goal",
]

SYSTEM_RADIUS_M: float = 0.5
"""Radius of the paper's collision check (the code's system radius), m. Not the 0.75 m
factor radius (system plus safety radius)."""

ROTATION_THRESHOLD_DEG: float = 10.0
"""Payload heading change above which a formation turns before it translates, deg (the
authors' `centroid_rotation_threshold`). The closed-loop expert uses it exactly."""

CENTROID_ROTATION_THRESHOLD_RAD: float = round(math.radians(ROTATION_THRESHOLD_DEG), 5)
"""`ROTATION_THRESHOLD_DEG` as the authors' code writes it, to five digits (0.17453), rad: the
paper's kinematic reproduction and the rotation count use it, so they match the code."""

SUMMARY_KEYS: tuple[str, ...] = (
    "success",
    "distance_to_goal_m",
    "avg_deviation_m",
    "max_inter_robot_error_m",
    "path_length_m",
    "optimization_time_s",
    "time_to_goal_s",
    "collisions",
    "min_clearance_m",
    "peak_joint_force_n",
    "mean_lateral_slip_mps",
)
"""Keys of `summarize_episode`, in this order."""

# Upper bound on (time steps × pairs) per block in `max_inter_robot_error`: with I = 128
# (8128 pairs) that is 129 steps, and the largest temporary, (chunk, pairs, 2), is 16 MiB.
_PAIR_CHUNK_ELEMENTS = 1 << 20

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------- validation


def _check_shape(name: str, arr: np.ndarray, shapes: Sequence[Sequence[int | None]]) -> None:
    """Raises ValueError naming `name` unless `arr` matches one of `shapes` (None: any size)."""
    for shape in shapes:
        if arr.ndim == len(shape) and all(
            s is None or s == n for s, n in zip(shape, arr.shape, strict=True)
        ):
            return
    want = " or ".join(
        "(" + ", ".join("*" if s is None else str(s) for s in sh) + ")" for sh in shapes
    )
    raise ValueError(f"{name} must have shape {want}, got {arr.shape}")


def _array(name: str, value: ArrayLike, shape: Sequence[int | None]) -> FloatArray:
    """Returns `value` as float64 after checking its shape (None: any size)."""
    arr = np.asarray(value, dtype=np.float64)
    _check_shape(name, arr, [shape])
    return arr


def _same_length(names: Sequence[str], arrays: Sequence[np.ndarray]) -> int:
    """Returns the common leading length, raising ValueError naming the fields if they differ."""
    lengths = {a.shape[0] for a in arrays}
    if len(lengths) != 1:
        got = ", ".join(f"{n}: {a.shape[0]}" for n, a in zip(names, arrays, strict=True))
        raise ValueError(f"{' and '.join(names)} must have the same length T, got {got}")
    return lengths.pop()


def _nonempty(name: str, arr: np.ndarray) -> None:
    if arr.shape[0] == 0:
        raise ValueError(f"{name} must contain at least one sample, got shape {arr.shape}")


def _obstacle_xy(obstacles: ArrayLike) -> FloatArray:
    """Obstacle centres (M, 2) from (M, 2) or (M, 3) rows; any empty array means no obstacles."""
    arr = np.asarray(obstacles, dtype=np.float64)
    if arr.size == 0:
        return np.empty((0, 2))
    _check_shape("obstacles", arr, [(None, 2), (None, 3)])
    return arr[:, :2]


# --------------------------------------------------------------------------- paper metrics


def average_deviation_indexed(centroid_xy: ArrayLike, reference_xy: ArrayLike) -> float:
    """The paper's average deviation (as the code computes it): mean_k ||r_k − c_k||,
    index by index.

    Includes k = 0. Accumulated in float64; the authors' code used float32, which differs
    by ~1e-7 relative.

    Args:
        centroid_xy: (T, 2) executed centroid positions, m.
        reference_xy: (T, 2) reference positions r_0..r_N at the same indices, m.

    Returns:
        Mean Euclidean distance, m.
    """
    c = _array("centroid_xy", centroid_xy, (None, 2))
    r = _array("reference_xy", reference_xy, (None, 2))
    _same_length(("centroid_xy", "reference_xy"), (c, r))
    _nonempty("centroid_xy", c)
    return float(np.mean(np.linalg.norm(r - c, axis=1)))


def average_deviation_from_path(
    centroid_xy: ArrayLike, start_xy: ArrayLike, goal_xy: ArrayLike
) -> float:
    """Mean distance of the centroid samples to the straight segment start→goal.

    Each sample is measured to its closest point on the segment, so no index correspondence
    with a reference is needed (e.g. a physics trace sampled at a fixed rate).

    Args:
        centroid_xy: (T, 2) centroid positions, m.
        start_xy: (2,) segment start, m.
        goal_xy: (2,) segment end, m.

    Returns:
        Mean distance to the segment, m (to the point if start equals goal).
    """
    c = _array("centroid_xy", centroid_xy, (None, 2))
    a = _array("start_xy", start_xy, (2,))
    b = _array("goal_xy", goal_xy, (2,))
    _nonempty("centroid_xy", c)
    ab = b - a
    length_sq = float(ab @ ab)
    s = np.zeros(len(c)) if length_sq == 0.0 else np.clip((c - a) @ ab / length_sq, 0.0, 1.0)
    closest = a + s[:, None] * ab
    return float(np.mean(np.linalg.norm(c - closest, axis=1)))


def path_length(xy: ArrayLike) -> float:
    """Polyline length Σ ||p_{k+1} − p_k|| (float64 here, float32 in the code).

    Args:
        xy: (T, 2) positions, m.

    Returns:
        Length, m (0 for a single sample).
    """
    p = _array("xy", xy, (None, 2))
    _nonempty("xy", p)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def distance_to_goal(final_xy: ArrayLike, goal_xy: ArrayLike) -> float:
    """Euclidean distance ||c_N − g|| of the final position to the goal.

    Args:
        final_xy: (2,) final position, m.
        goal_xy: (2,) goal position, m.

    Returns:
        Distance, m.
    """
    p = _array("final_xy", final_xy, (2,))
    g = _array("goal_xy", goal_xy, (2,))
    return float(np.linalg.norm(p - g))


def max_inter_robot_error(robot_xy: ArrayLike, alive: ArrayLike | None = None) -> float:
    """Largest change of any inter-robot distance from its initial value.

    max over t and pairs i < j of | ||p_i(t) − p_j(t)|| − ||p_i(0) − p_j(0)|| |, over pairs
    alive both at t and at 0. A reconstruction: the authors' code does not compute it.
    Evaluated in time chunks so memory stays bounded (I = 128, T in the thousands is fine).

    Args:
        robot_xy: (T, I, 2) robot positions, m. Entries of dead robots may be NaN.
        alive: (T, I) bool, True where the robot is present; None means all alive.

    Returns:
        Error, m; NaN if no pair is alive at both times.
    """
    p = _array("robot_xy", robot_xy, (None, None, 2))
    n_steps, n_robots = p.shape[:2]
    mask = np.ones((n_steps, n_robots), dtype=bool) if alive is None else np.asarray(alive, bool)
    _check_shape("alive", mask, [(n_steps, n_robots)])
    _nonempty("robot_xy", p)
    i, j = np.triu_indices(n_robots, k=1)
    if i.size == 0:
        return math.nan
    d0 = np.linalg.norm(p[0, i] - p[0, j], axis=-1)
    alive0 = mask[0, i] & mask[0, j]
    chunk = max(1, _PAIR_CHUNK_ELEMENTS // i.size)
    worst = -math.inf
    for t0 in range(0, n_steps, chunk):
        pc, mc = p[t0 : t0 + chunk], mask[t0 : t0 + chunk]
        valid = mc[:, i] & mc[:, j] & alive0
        if not valid.any():
            continue
        err = np.abs(np.linalg.norm(pc[:, i] - pc[:, j], axis=-1) - d0)
        worst = max(worst, float(np.max(err[valid])))
    return worst if worst > -math.inf else math.nan


def min_obstacle_distance(centroid_xy: ArrayLike, obstacles: ArrayLike) -> float:
    """Smallest distance from any centroid sample to any obstacle centre.

    Args:
        centroid_xy: (T, 2) centroid positions, m.
        obstacles: (M, 2) centres or (M, 3) rows (x, y, radius), m; the radius is ignored.

    Returns:
        Distance, m; inf when there are no obstacles.
    """
    c = _array("centroid_xy", centroid_xy, (None, 2))
    o = _obstacle_xy(obstacles)
    if len(o) == 0 or len(c) == 0:
        return math.inf
    return float(np.min(np.linalg.norm(c[:, None, :] - o[None, :, :], axis=-1)))


def collision_flags(
    centroid_xy: ArrayLike, obstacles: ArrayLike, system_radius: float = SYSTEM_RADIUS_M
) -> NDArray[np.bool_]:
    """Per-sample paper collision test: centroid strictly within system_radius of a centre.

    Args:
        centroid_xy: (T, 2) centroid positions, m.
        obstacles: (M, 2) or (M, 3) obstacle rows, m; only the centres are used.
        system_radius: Radius of the check, m (0.5 in the code, not the 0.75 factor radius).

    Returns:
        (T,) bool.
    """
    c = _array("centroid_xy", centroid_xy, (None, 2))
    o = _obstacle_xy(obstacles)
    if len(o) == 0:
        return np.zeros(len(c), dtype=bool)
    dist = np.linalg.norm(c[:, None, :] - o[None, :, :], axis=-1)
    return np.any(dist < system_radius, axis=1)


def paper_collision(
    centroid_xy: ArrayLike, obstacles: ArrayLike, system_radius: float = SYSTEM_RADIUS_M
) -> bool:
    """The paper's collision flag (Table I "obstacle free" is its negation).

    Only the discrete states are tested, not the segments between them or the footprints.

    Args:
        centroid_xy: (T, 2) centroid positions, m.
        obstacles: (M, 2) or (M, 3) obstacle rows, m; only the centres are used.
        system_radius: Radius of the check, m.

    Returns:
        True if any sample is strictly within system_radius of an obstacle centre.
    """
    return bool(np.any(collision_flags(centroid_xy, obstacles, system_radius)))


def formation_rotations(
    centroid_heading: ArrayLike, threshold: float = CENTROID_ROTATION_THRESHOLD_RAD
) -> int:
    """Number of steps whose heading change, wrapped to [−π, π), exceeds threshold in size.

    Args:
        centroid_heading: (T,) centroid headings, rad (any wrapping).
        threshold: Minimum |Δθ| that counts, rad (10° by default, as in the code).

    Returns:
        Count of steps k with |wrap(θ_{k+1} − θ_k)| > threshold.
    """
    h = _array("centroid_heading", centroid_heading, (None,))
    dh = np.mod(np.diff(h) + math.pi, 2.0 * math.pi) - math.pi
    return int(np.count_nonzero(np.abs(dh) > threshold))


# --------------------------------------------------------------------------- time and physics


def time_to_goal(times: ArrayLike, distances_to_goal: ArrayLike, tolerance: float) -> float:
    """First time at which the distance to the goal is within tolerance.

    Args:
        times: (T,) sample times, s.
        distances_to_goal: (T,) distances to the goal at those times, m.
        tolerance: Goal tolerance, m (inclusive).

    Returns:
        Time, s; NaN if the goal is never reached.
    """
    t = _array("times", times, (None,))
    d = _array("distances_to_goal", distances_to_goal, (None,))
    _same_length(("times", "distances_to_goal"), (t, d))
    if not tolerance >= 0.0:
        raise ValueError(f"tolerance must be >= 0 m, got {tolerance}")
    reached = np.flatnonzero(d <= tolerance)
    return float(t[reached[0]]) if reached.size else math.nan


def mean_lateral_slip(lateral_speed: ArrayLike) -> float:
    """Mean absolute sideways (body-frame lateral) robot speed over time and robots.

    NaN entries (dead robots) are ignored.

    Args:
        lateral_speed: (T, I) body-frame lateral speed of each robot, m/s; NaN for dead robots.

    Returns:
        Mean |v_lat|, m/s; NaN if every entry is NaN.
    """
    v = _array("lateral_speed", lateral_speed, (None, None))
    kept = np.abs(v[~np.isnan(v)])
    return float(np.mean(kept)) if kept.size else math.nan


def peak_joint_force(joint_force: ArrayLike) -> float:
    """Largest robot–payload joint force magnitude over time and robots.

    NaN entries (dead robots) are ignored.

    Args:
        joint_force: (T, I) force magnitude at each robot–payload joint, N; NaN for dead robots.

    Returns:
        Peak |F|, N; NaN if every entry is NaN.
    """
    f = _array("joint_force", joint_force, (None, None))
    kept = np.abs(f[~np.isnan(f)])
    return float(np.max(kept)) if kept.size else math.nan


def min_clearance(clearance: ArrayLike) -> float:
    """Smallest clearance over the episode.

    Args:
        clearance: (T,) distance between the closest robot/payload surface and obstacle, m.

    Returns:
        Minimum, m; inf for an empty trace. NaN entries propagate.
    """
    c = _array("clearance", clearance, (None,))
    return float(np.min(c)) if c.size else math.inf


def count_contacts(contact_flags: ArrayLike) -> int:
    """Number of contact onsets (rising edges), so a contact lasting many steps counts once.

    A contact already present at the first sample counts. With (T, K) flags each of the K
    channels (e.g. body pairs) is counted separately and the counts are summed.

    Args:
        contact_flags: (T,) or (T, K) bool (or 0/1) contact indicators.

    Returns:
        Number of onsets.
    """
    flags = np.asarray(contact_flags, dtype=bool)
    _check_shape("contact_flags", flags, [(None,), (None, None)])
    flags = flags.reshape(flags.shape[0], -1)
    previous = np.vstack([np.zeros((1, flags.shape[1]), dtype=bool), flags[:-1]])
    return int(np.count_nonzero(flags & ~previous))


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
        contacts: (T,) or (T, K) contact flags; None applies the paper's point check to the
            centroid at each sample (`collision_flags`).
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
        times = _array("times", self.times, (None,))
        _nonempty("times", times)
        if np.any(np.diff(times) < 0):
            raise ValueError("times must be non-decreasing")
        n = len(times)
        robot_xy = _array("robot_xy", self.robot_xy, (n, None, 2))
        n_robots = robot_xy.shape[1]
        fields: dict[str, Any] = {
            "times": times,
            "centroid_xy": _array("centroid_xy", self.centroid_xy, (n, 2)),
            "centroid_heading": _array("centroid_heading", self.centroid_heading, (n,)),
            "robot_xy": robot_xy,
            "start_xy": _array("start_xy", self.start_xy, (2,)),
            "goal_xy": _array("goal_xy", self.goal_xy, (2,)),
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
            fields[name] = None if value is None else _array(name, value, shape)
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
    _check_shape(name, mask, shapes)
    return mask


def _obstacle_rows(obstacles: ArrayLike | None) -> FloatArray:
    """Obstacle rows as float64 (M, 2) or (M, 3); None or empty becomes (0, 3)."""
    if obstacles is None or np.size(obstacles) == 0:
        return np.empty((0, 3))
    _obstacle_xy(obstacles)
    return np.asarray(obstacles, dtype=np.float64)


def summarize_episode(trace: EpisodeTrace) -> dict[str, bool | int | float]:
    """All episode metrics as a flat dict of Python scalars with keys `SUMMARY_KEYS`.

    Values are plain bool/int/float, so `json.dumps` works; NaN means "never" or "not
    measured" (Python's json writes it as `NaN`).

    Args:
        trace: The validated episode trace.

    Returns:
        Metric name → value; see the module docstring for definitions and units.
    """
    if trace.reference_xy is not None:
        deviation = average_deviation_indexed(trace.centroid_xy, trace.reference_xy)
    else:
        deviation = average_deviation_from_path(trace.centroid_xy, trace.start_xy, trace.goal_xy)
    distances = np.linalg.norm(trace.centroid_xy - trace.goal_xy, axis=1)
    if trace.contacts is not None:
        contacts = trace.contacts
    else:
        contacts = collision_flags(trace.centroid_xy, trace.obstacles)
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
