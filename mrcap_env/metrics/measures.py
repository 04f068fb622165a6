"""The episode metrics, one function each: pure, NumPy arrays in SI units (m, s, N, rad) in,
Python scalars out.

The paper's metrics follow the authors' `Metrics.h`; the inter-robot error is a
reconstruction from the paper's definition (docs/design-notes.md, "Metrics"); the physics
metrics (clearance, contacts, joint force, lateral slip) are this toolkit's own.
`summarize_episode` (in `episode`) applies them to a trace; `spec.METRICS` says what each key
of its result means.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrcap_env.metrics.checks import (
    as_array,
    check_shape,
    nonempty,
    obstacle_xy,
    same_length,
)

__all__ = [
    "CENTROID_ROTATION_THRESHOLD_RAD",
    "ROTATION_THRESHOLD_DEG",
    "SYSTEM_RADIUS_M",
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
    "path_collision",
    "path_collision_flags",
    "path_obstacle_distance",
    "sample_path_distances",
    "path_length",
    "peak_joint_force",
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

# Upper bound on (time steps × pairs) per block in `max_inter_robot_error`: with I = 128
# (8128 pairs) that is 129 steps, and the largest temporary, (chunk, pairs, 2), is 16 MiB.
_PAIR_CHUNK_ELEMENTS = 1 << 20

ALL_PAIRS_ROBOTS = 128
"""Teams up to this size get `max_inter_robot_error` over every pair; larger ones over a fixed
set of about `NEIGHBOUR_PAIRS` + 1 pairs per robot, so its cost stays near-linear in the team."""
NEIGHBOUR_PAIRS = 8
"""Pairs per robot of a large team in `max_inter_robot_error`: half by x order, half by y."""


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
    c = as_array("centroid_xy", centroid_xy, (None, 2))
    r = as_array("reference_xy", reference_xy, (None, 2))
    same_length(("centroid_xy", "reference_xy"), (c, r))
    nonempty("centroid_xy", c)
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
    c = as_array("centroid_xy", centroid_xy, (None, 2))
    a = as_array("start_xy", start_xy, (2,))
    b = as_array("goal_xy", goal_xy, (2,))
    nonempty("centroid_xy", c)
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
    p = as_array("xy", xy, (None, 2))
    nonempty("xy", p)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def distance_to_goal(final_xy: ArrayLike, goal_xy: ArrayLike) -> float:
    """Euclidean distance ||c_N − g|| of the final position to the goal.

    Args:
        final_xy: (2,) final position, m.
        goal_xy: (2,) goal position, m.

    Returns:
        Distance, m.
    """
    p = as_array("final_xy", final_xy, (2,))
    g = as_array("goal_xy", goal_xy, (2,))
    return float(np.linalg.norm(p - g))


def max_inter_robot_error(robot_xy: ArrayLike, alive: ArrayLike | None = None) -> float:
    """Largest change of any inter-robot distance from its initial value.

    max over t and pairs i < j of | ||p_i(t) − p_j(t)|| − ||p_i(0) − p_j(0)|| |, over pairs
    alive both at t and at 0. A reconstruction: the authors' code does not compute it.
    Evaluated in time chunks so memory stays bounded (I = 128, T in the thousands is fine).
    Teams of more than `ALL_PAIRS_ROBOTS` robots are checked over about `NEIGHBOUR_PAIRS` + 1
    pairs per robot (`_bounded_pairs`: neighbours in x and in y order at t = 0, and one robot
    half the team away), which keeps the cost near-linear in I but can miss a distortion that
    only the unchecked pairs see.

    Args:
        robot_xy: (T, I, 2) robot positions, m. Entries of dead robots may be NaN.
        alive: (T, I) bool, True where the robot is present; None means all alive.

    Returns:
        Error, m; NaN if no pair is alive at both times.
    """
    p = as_array("robot_xy", robot_xy, (None, None, 2))
    n_steps, n_robots = p.shape[:2]
    mask = np.ones((n_steps, n_robots), dtype=bool) if alive is None else np.asarray(alive, bool)
    check_shape("alive", mask, [(n_steps, n_robots)])
    nonempty("robot_xy", p)
    if n_robots <= ALL_PAIRS_ROBOTS:
        i, j = np.triu_indices(n_robots, k=1)
    else:
        i, j = _bounded_pairs(p[0])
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


def _bounded_pairs(xy0: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(i, j), i < j: each robot with the `NEIGHBOUR_PAIRS` // 2 robots after it in x order
    and in y order at t = 0 (near ones, found in O(I log I)), and one half the team away."""
    n = len(xy0)
    k = max(1, min(NEIGHBOUR_PAIRS // 2, n - 1))
    finite = np.where(np.isfinite(xy0), xy0, 0.0)
    pairs = [np.stack([np.arange(n), (np.arange(n) + n // 2) % n], axis=1)]
    for axis in (0, 1):
        order = np.lexsort((finite[:, 1 - axis], finite[:, axis]))
        for shift in range(1, k + 1):
            pairs.append(np.stack([order[:-shift], order[shift:]], axis=1))
    both = np.sort(np.concatenate(pairs), axis=1)
    both = np.unique(both[both[:, 0] != both[:, 1]], axis=0)
    return both[:, 0], both[:, 1]


def sample_path_distances(path_xy: ArrayLike, obstacles: ArrayLike) -> NDArray[np.float64]:
    """Per sample, the smallest distance to any obstacle centre of the path that reached it:
    sample 0 itself, then the straight segment from sample t - 1 to sample t.

    The pure kinematic simulation moves the centroid along the straight segment between two
    plan samples, so a centre between the samples is closer than any sample is.

    Args:
        path_xy: (T, 2) positions, m, in order.
        obstacles: (M, 2) centres or (M, 3) rows (x, y, radius), m; the radius is ignored.

    Returns:
        (T,) distances, m; inf when there are no obstacles.
    """
    c = as_array("path_xy", path_xy, (None, 2))
    o = obstacle_xy(obstacles)
    out = np.full(len(c), math.inf)
    if len(o) == 0 or len(c) == 0:
        return out
    a = np.vstack([c[:1], c[:-1]])  # segment t ends at sample t; sample 0 is a point
    step = c - a
    length2 = np.einsum("sd,sd->s", step, step)
    block = max(1, _PAIR_CHUNK_ELEMENTS // len(o))
    for s0 in range(0, len(a), block):
        sa, sd, sl = a[s0 : s0 + block], step[s0 : s0 + block], length2[s0 : s0 + block]
        rel = o[None, :, :] - sa[:, None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(sl[:, None] > 0, np.einsum("smd,sd->sm", rel, sd) / sl[:, None], 0.0)
        t = np.clip(t, 0.0, 1.0)
        gap = rel - t[..., None] * sd[:, None, :]
        out[s0 : s0 + block] = np.min(np.linalg.norm(gap, axis=-1), axis=1)
    return out


def path_obstacle_distance(path_xy: ArrayLike, obstacles: ArrayLike) -> float:
    """Smallest distance from the path's straight segments to any obstacle centre.

    Args:
        path_xy: (T, 2) positions, m, in order; one sample is a point.
        obstacles: (M, 2) centres or (M, 3) rows (x, y, radius), m; the radius is ignored.

    Returns:
        Distance, m; inf when there are no obstacles (`sample_path_distances`' minimum).
    """
    return float(np.min(sample_path_distances(path_xy, obstacles), initial=math.inf))


def path_collision_flags(
    path_xy: ArrayLike, obstacles: ArrayLike, system_radius: float = SYSTEM_RADIUS_M
) -> NDArray[np.bool_]:
    """Per sample, the kinematic world's collision test on the path that reached it: strictly
    within `system_radius` of an obstacle centre (`sample_path_distances`). Its count of
    onsets is the kinematic world's `collisions`, its any() the `collision` flag.

    Returns:
        (T,) bool.
    """
    return sample_path_distances(path_xy, obstacles) < system_radius


def path_collision(
    path_xy: ArrayLike, obstacles: ArrayLike, system_radius: float = SYSTEM_RADIUS_M
) -> bool:
    """The paper's collision test along the whole path: some point of a segment between two
    samples is strictly within `system_radius` of an obstacle centre (`paper_collision` tests
    the samples alone).

    Args:
        path_xy: (T, 2) positions, m.
        obstacles: (M, 2) or (M, 3) obstacle rows, m; only the centres are used.
        system_radius: Radius of the check, m.
    """
    return bool(np.any(path_collision_flags(path_xy, obstacles, system_radius)))


def min_obstacle_distance(centroid_xy: ArrayLike, obstacles: ArrayLike) -> float:
    """Smallest distance from any centroid sample to any obstacle centre.

    Args:
        centroid_xy: (T, 2) centroid positions, m.
        obstacles: (M, 2) centres or (M, 3) rows (x, y, radius), m; the radius is ignored.

    Returns:
        Distance, m; inf when there are no obstacles.
    """
    c = as_array("centroid_xy", centroid_xy, (None, 2))
    o = obstacle_xy(obstacles)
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
    c = as_array("centroid_xy", centroid_xy, (None, 2))
    o = obstacle_xy(obstacles)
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
    h = as_array("centroid_heading", centroid_heading, (None,))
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
    t = as_array("times", times, (None,))
    d = as_array("distances_to_goal", distances_to_goal, (None,))
    same_length(("times", "distances_to_goal"), (t, d))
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
    v = as_array("lateral_speed", lateral_speed, (None, None))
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
    f = as_array("joint_force", joint_force, (None, None))
    kept = np.abs(f[~np.isnan(f)])
    return float(np.max(kept)) if kept.size else math.nan


def min_clearance(clearance: ArrayLike) -> float:
    """Smallest clearance over the episode.

    Args:
        clearance: (T,) distance between the closest robot/payload surface and obstacle, m.

    Returns:
        Minimum, m; inf for an empty trace. NaN entries propagate.
    """
    c = as_array("clearance", clearance, (None,))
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
    check_shape("contact_flags", flags, [(None,), (None, None)])
    flags = flags.reshape(flags.shape[0], -1)
    previous = np.vstack([np.zeros((1, flags.shape[1]), dtype=bool), flags[:-1]])
    return int(np.count_nonzero(flags & ~previous))
