"""Robot formations: attachment points (R_i [m], psi_i [rad]) in the payload frame."""

from __future__ import annotations

import math

import numpy as np

HARDWARE = ((0.478292, 0.86401), (0.47928, 2.16399), (0.455582, 4.08139), (0.475362, 5.31982))
"""The authors' four Waffle Pis, as measured on their hardware (R_i [m], psi_i [rad])."""

NAMES = ("square", "gazebo", "hardware", "ring", "grid", "stacked")
"""`square`: the paper's R = 0.6 m at psi = pi/4 + k pi/2 (a ring for I != 4);
`gazebo`: robots at (+-1, +-1) m (a ring of radius sqrt(2) m for I != 4);
`hardware`: the measured hardware formation (I = 4 only);
`ring`: I robots evenly on the smallest circle that keeps them apart;
`grid`: a compact near-square grid, for large teams;
`stacked`: the authors' code for any I, robot i at `square`'s point i mod 4 (robots beyond four
share those points, so only a `checks="kinematic"` scenario takes I > 4)."""

_GAP = 0.05
"""Clearance kept between the swept discs of neighbouring robots [m]."""


def _ring(n: int, radius: float, phase: float, robot_radius: float) -> tuple:
    if n == 1:
        return ((0.0, 0.0),)
    spacing = 2.0 * robot_radius + _GAP
    radius = max(radius, spacing / (2.0 * math.sin(math.pi / n)))
    return tuple((radius, (phase + 2.0 * math.pi * k / n) % (2.0 * math.pi)) for k in range(n))


def _grid(n: int, robot_radius: float) -> tuple:
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    spacing = 2.0 * robot_radius + _GAP
    xy = [
        ((c - (cols - 1) / 2) * spacing, (r - (rows - 1) / 2) * spacing)
        for r in range(rows)
        for c in range(cols)
    ][:n]
    xy = np.asarray(xy) - np.mean(xy, axis=0)
    return tuple((float(np.hypot(x, y)), float(math.atan2(y, x) % (2 * math.pi))) for x, y in xy)


def resolve(spec: str | tuple, n: int, robot_radius: float) -> tuple[tuple[float, float], ...]:
    """Return the (R_i, psi_i) of `n` robots for a formation name or explicit tuple."""
    if not isinstance(spec, str):
        pairs = tuple((float(r), float(p)) for r, p in spec)
        if len(pairs) != n:
            raise ValueError(f"scenario.formation has {len(pairs)} entries but n_robots={n}")
        if any(r < 0 or not math.isfinite(r) or not math.isfinite(p) for r, p in pairs):
            raise ValueError(f"scenario.formation={pairs!r}: R_i must be finite and >= 0")
        return pairs
    if spec == "square":
        return _ring(n, 0.6, math.pi / 4, robot_radius)
    if spec == "gazebo":
        return _ring(n, math.sqrt(2.0), math.pi / 4, robot_radius)
    if spec == "hardware":
        if n != 4:
            raise ValueError(f"scenario.formation='hardware' needs n_robots=4, got {n}")
        return HARDWARE
    if spec == "ring":
        return _ring(n, 0.0, 0.0, robot_radius)
    if spec == "grid":
        return _grid(n, robot_radius)
    if spec == "stacked":
        return tuple((0.6, math.pi / 4 + (i % 4) * math.pi / 2) for i in range(n))
    raise ValueError(f"scenario.formation={spec!r}: unknown; known formations are {NAMES}")


def offsets(pairs: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Cartesian attachment points (I, 2) [m] in the payload frame."""
    polar = np.asarray(pairs, dtype=float).reshape(-1, 2)
    return np.stack([polar[:, 0] * np.cos(polar[:, 1]), polar[:, 0] * np.sin(polar[:, 1])], axis=1)


def check_no_overlap(pairs: tuple[tuple[float, float], ...], robot_radius: float) -> None:
    """Raise ValueError if two robots could touch while pivoting under the payload."""
    xy = offsets(pairs)
    if len(xy) < 2:
        return
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy)) * 1e9
    i, j = np.unravel_index(np.argmin(d), d.shape)
    if d[i, j] < 2.0 * robot_radius:
        raise ValueError(
            f"scenario.formation: robots {i} and {j} are {d[i, j]:.3f} m apart, closer than "
            f"the {2 * robot_radius:.3f} m their footprints need to pivot"
        )
