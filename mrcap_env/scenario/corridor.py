"""Grid search for a collision-free corridor for a disc among circular obstacles (pure NumPy)."""

from __future__ import annotations

import heapq
import math

import numpy as np

Area = tuple[float, float, float, float]

MAX_CELLS = 250_000
"""Most grid cells of one search; a larger area gets cells larger than the requested size."""


def _free_grid(obstacles: np.ndarray, radius: float, area: Area, cell: float):
    x0, y0, x1, y1 = area
    xs = np.arange(x0, x1 + cell, cell)
    ys = np.arange(y0, y1 + cell, cell)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = np.ones(gx.shape, dtype=bool)
    for ox, oy, r in np.asarray(obstacles, dtype=float).reshape(-1, 3):
        free &= np.hypot(gx - ox, gy - oy) > r + radius
    return free


def _cell(xy: np.ndarray, area: Area, cell: float, shape: tuple[int, int]) -> tuple[int, int]:
    i = int(np.clip(round((xy[0] - area[0]) / cell), 0, shape[0] - 1))
    j = int(np.clip(round((xy[1] - area[1]) / cell), 0, shape[1] - 1))
    return i, j


def grid_path(
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    obstacles: np.ndarray,
    radius: float,
    area: Area,
    cell: float = 0.1,
) -> np.ndarray | None:
    """Shortest 8-connected grid path (P, 2) [m] for a disc of `radius` [m], or None.

    The start and goal cells are always treated as free, so a start that is already too close
    to an obstacle still gets a way out. The path is shortened by line-of-sight pruning. An
    area of more than `MAX_CELLS` cells is searched on coarser cells, so the search stays
    within a few seconds and megabytes whatever the world's extent.
    """
    x0, y0, x1, y1 = area
    cell = max(cell, math.sqrt((x1 - x0) * (y1 - y0) / MAX_CELLS))
    free = _free_grid(obstacles, radius, area, cell)
    src = _cell(np.asarray(start_xy), area, cell, free.shape)
    dst = _cell(np.asarray(goal_xy), area, cell, free.shape)
    free[src] = free[dst] = True
    cost = {src: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    queue = [(0.0, src)]
    steps = [(a, b, float(np.hypot(a, b))) for a in (-1, 0, 1) for b in (-1, 0, 1) if a or b]
    while queue:
        c, node = heapq.heappop(queue)
        if node == dst:
            break
        if c > cost[node]:
            continue
        for a, b, length in steps:
            nxt = (node[0] + a, node[1] + b)
            if not (0 <= nxt[0] < free.shape[0] and 0 <= nxt[1] < free.shape[1]) or not free[nxt]:
                continue
            new = c + length
            if new < cost.get(nxt, np.inf):
                cost[nxt] = new
                parent[nxt] = node
                heapq.heappush(queue, (new, nxt))
    if dst not in cost:
        return None
    cells = [dst]
    while cells[-1] != src:
        cells.append(parent[cells[-1]])
    cells.reverse()
    points = np.array(cells, dtype=float) * cell + np.array(area[:2])
    points[0], points[-1] = start_xy, goal_xy
    return _prune(points, free, area, cell)


def _visible(a: np.ndarray, b: np.ndarray, free: np.ndarray, area: Area, cell: float) -> bool:
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / (0.5 * cell))) + 1)
    for t in np.linspace(0.0, 1.0, n)[1:-1]:
        if not free[_cell(a + t * (b - a), area, cell, free.shape)]:
            return False
    return True


def _prune(points: np.ndarray, free: np.ndarray, area: Area, cell: float) -> np.ndarray:
    kept = [points[0]]
    i = 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not _visible(points[i], points[j], free, area, cell):
            j -= 1
        kept.append(points[j])
        i = j
    return np.array(kept)


def corridor_exists(
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    obstacles: np.ndarray,
    radius: float,
    area: Area,
    cell: float = 0.1,
) -> bool:
    """Can a disc of `radius` [m] go from start to goal between the obstacles?"""
    return grid_path(start_xy, goal_xy, obstacles, radius, area, cell) is not None


def resample(polyline: np.ndarray, n_points: int) -> np.ndarray:
    """`n_points` positions evenly spaced by arc length along a polyline (P, 2) [m]."""
    seg = np.hypot(*np.diff(polyline, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(polyline[:1], n_points, axis=0)
    t = np.linspace(0.0, s[-1], n_points)
    return np.column_stack([np.interp(t, s, polyline[:, 0]), np.interp(t, s, polyline[:, 1])])
