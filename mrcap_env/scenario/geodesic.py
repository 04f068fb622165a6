"""Geodesic distance to the goal for the team's disc: the length of the shortest way around the
obstacles, on the free-cell grid of the corridor search (`mrcap_env.scenario.corridor`).

`GeodesicField` is Dijkstra from the goal over the 8-connected free cells. Cells in sight of
the goal are seeded with their straight-line distance; the search gives the cells behind
obstacles (8-connected there: a few per cent long). Cells the disc cannot occupy (too near an
obstacle, or cut off) take the distance of the nearest free cell plus the straight way to it.
The field keeps the excess over the straight-line distance per cell and reads it back by
bilinear interpolation (at the nearest border point off the grid), added to the exact
straight-line distance: so it is the Euclidean distance to the goal to the last millimetre
wherever no obstacle is in the way, grows by the detour behind obstacles, and is finite and
continuous everywhere the payload can be. `GeodesicFields` holds
one field per team of a batch and reads all of them in one NumPy pass.
"""

from __future__ import annotations

import math

import numpy as np

from mrcap_env.scenario.corridor import MAX_CELLS, _free_grid, _grid_graph

CELL = 0.1
"""Grid cell size [m] (the corridor search's)."""
MARGIN = 2.0
"""Free space around the bounding box of start, goal and obstacles [m], beyond the disc."""
SEED_RADIUS = 0.3
"""If no free cell is in sight of the goal, cells within this distance of it seed the search
at their straight-line distance [m]."""


class GeodesicField:
    """Geodesic distance [m] to `goal_xy` for a disc of `radius` among circular obstacles.

    Args:
        start_xy: The episode's start (2,) [m]; with the goal and the obstacles it sets the grid.
        goal_xy: The goal (2,) [m].
        obstacles: (M, 3) circles (x, y, r) [m].
        radius: The team's disc [m] (`Scenario.team_radius`).
        cell: Grid cell size [m] (enlarged to keep at most `MAX_CELLS` cells).
    """

    def __init__(
        self,
        start_xy: np.ndarray,
        goal_xy: np.ndarray,
        obstacles: np.ndarray,
        radius: float,
        cell: float = CELL,
    ) -> None:
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        goal = np.asarray(goal_xy, dtype=float)[:2]
        points = np.vstack([np.asarray(start_xy, dtype=float)[:2], goal, obstacles[:, :2]])
        margin = radius + MARGIN
        x0, y0 = points.min(axis=0) - margin
        x1, y1 = points.max(axis=0) + margin
        cell = max(cell, math.sqrt((x1 - x0) * (y1 - y0) / MAX_CELLS))
        area = (float(x0), float(y0), float(x1), float(y1))
        free = _free_grid(obstacles, radius, area, cell)
        self.origin = np.array([x0, y0])
        self.cell = cell
        self.goal = goal
        distance, straight = _distances(free, goal, obstacles, radius, self.origin, cell)
        self.excess = np.maximum(distance - straight, 0.0)
        """(nx, ny) geodesic minus straight-line distance [m] at each cell centre."""

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """Distances [m] at points (..., 2)."""
        points = np.asarray(xy, dtype=float)
        shape = np.array([self.excess.shape])
        grid = (self.excess[None], self.origin[None], np.array([self.cell]), shape)
        excess = _interpolate(*grid, points.reshape(1, -1, 2)).reshape(points.shape[:-1])
        return np.hypot(points[..., 0] - self.goal[0], points[..., 1] - self.goal[1]) + excess


def _distances(
    free: np.ndarray,
    goal: np.ndarray,
    obstacles: np.ndarray,
    radius: float,
    origin: np.ndarray,
    cell: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre geodesic and straight-line distances [m]. Free cells in sight of the goal
    (the straight segment clears every obstacle by the disc's radius) get the straight-line
    distance; Dijkstra through free cells from those gives the cells behind obstacles; a cell
    the disc cannot occupy (or cannot reach) takes the value of the nearest free cell plus the
    way to it (`_fill`)."""
    nx, ny = free.shape
    xs = origin[0] + cell * np.arange(nx)
    ys = origin[1] + cell * np.arange(ny)
    straight = np.hypot(xs[:, None] - goal[0], ys[None, :] - goal[1]) / cell  # [cells]
    seeds = free & _in_sight(goal, obstacles, radius, xs, ys)
    if not seeds.any():  # the goal itself lies in blocked cells: seed its neighbourhood
        seeds = straight <= max(SEED_RADIUS / cell, 1.5)
    inside = _reach(free, seeds, straight)
    return cell * _fill(inside, np.isfinite(inside)), cell * straight


def _in_sight(
    goal: np.ndarray, obstacles: np.ndarray, radius: float, xs: np.ndarray, ys: np.ndarray
) -> np.ndarray:
    """(nx, ny): the segment from the goal to each cell centre keeps the disc clear of every
    obstacle (its distance to each centre exceeds radius + r)."""
    dx = xs[:, None] - goal[0] + 0.0 * ys[None, :]
    dy = ys[None, :] - goal[1] + 0.0 * xs[:, None]
    length2 = np.maximum(dx * dx + dy * dy, 1e-12)
    clear = np.ones(dx.shape, dtype=bool)
    for ox, oy, r in obstacles:
        t = np.clip(((ox - goal[0]) * dx + (oy - goal[1]) * dy) / length2, 0.0, 1.0)
        gap = np.hypot(goal[0] + t * dx - ox, goal[1] + t * dy - oy)
        clear &= gap > r + radius
    return clear


def _reach(open_cells: np.ndarray, seeds: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Shortest 8-connected distances [cells] through `open_cells` from a virtual source tied
    to each seed cell at its `start` value; inf where unreachable."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    nx, ny = open_cells.shape
    width = ny + 2
    bordered = np.zeros((nx + 2, width), dtype=bool)
    bordered[1:-1, 1:-1] = open_cells | seeds
    graph = _grid_graph(bordered.ravel(), width)
    n = graph.shape[0]
    index = np.flatnonzero(np.pad(seeds, 1).ravel()).astype(graph.indices.dtype)
    # The virtual source is row n; a tiny offset keeps a zero-length edge an edge.
    data = np.concatenate([graph.data, np.pad(start, 1).ravel()[index] + 1e-12])
    indices = np.concatenate([graph.indices, index])
    indptr = np.append(graph.indptr, graph.indptr[-1] + len(index))
    full = csr_matrix((data, indices, indptr), shape=(n + 1, n + 1))
    distance = dijkstra(full, indices=n)[:-1] - 1e-12
    return distance.reshape(nx + 2, width)[1:-1, 1:-1]


def _fill(values: np.ndarray, known: np.ndarray) -> np.ndarray:
    """`values` where `known`; elsewhere the value of the nearest known cell plus the straight
    way to it [cells]. Continuous across the edge of the free cells (a search through the
    blocked cells instead would let a cell just inside the edge in front of an obstacle take
    the way through it, a cliff where the payload can be); it changes abruptly only on the
    blocked cells' medial axis, deep inside the widened obstacle."""
    from scipy.ndimage import distance_transform_edt

    if known.all():
        return values
    distance, (i, j) = distance_transform_edt(~known, return_indices=True)
    return np.where(known, values, values[i, j] + distance)


def _interpolate(
    values: np.ndarray, origin: np.ndarray, cell: np.ndarray, shape: np.ndarray, xy: np.ndarray
) -> np.ndarray:
    """Bilinear reads of B grids (B, NX, NY) at points (B, P, 2) -> (B, P); a point off a
    grid reads its nearest border point."""
    rows = np.arange(values.shape[0])[:, None]
    upper = (shape - 1) * cell[:, None]
    clipped = np.clip(xy - origin[:, None, :], 0.0, upper[:, None, :])
    scaled = clipped / cell[:, None, None]
    low = np.minimum(np.floor(scaled).astype(int), np.maximum(shape[:, None, :] - 2, 0))
    frac = scaled - low
    i, j = low[..., 0], low[..., 1]
    i1 = np.minimum(i + 1, shape[:, None, 0] - 1)
    j1 = np.minimum(j + 1, shape[:, None, 1] - 1)
    fx, fy = frac[..., 0], frac[..., 1]
    v00, v10 = values[rows, i, j], values[rows, i1, j]
    v01, v11 = values[rows, i, j1], values[rows, i1, j1]
    inner = (v00 * (1 - fx) + v10 * fx) * (1 - fy) + (v01 * (1 - fx) + v11 * fx) * fy
    return inner


class GeodesicFields:
    """One `GeodesicField` per team of a batch, read together from one padded (B, NX, NY)
    array of their excess fields that grows to the largest grid so far.

    Args:
        n_teams: Teams B.
    """

    def __init__(self, n_teams: int) -> None:
        self.ready = np.zeros(n_teams, dtype=bool)
        self.values = np.zeros((n_teams, 1, 1))
        self.goal = np.zeros((n_teams, 2))
        self.origin = np.zeros((n_teams, 2))
        self.cell = np.ones(n_teams)
        self.shape = np.ones((n_teams, 2), dtype=int)

    def set(self, b: int, field: GeodesicField) -> None:
        """Team b's field (its new layout)."""
        nx, ny = field.excess.shape
        if nx > self.values.shape[1] or ny > self.values.shape[2]:
            grown = np.zeros((len(self.ready), max(nx, self.values.shape[1]),
                              max(ny, self.values.shape[2])))  # fmt: skip
            grown[:, : self.values.shape[1], : self.values.shape[2]] = self.values
            self.values = grown
        self.values[b, :nx, :ny] = field.excess
        self.origin[b], self.cell[b], self.shape[b] = field.origin, field.cell, (nx, ny)
        self.goal[b] = field.goal
        self.ready[b] = True

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """(B,) distances [m] of each team's point (B, 2) on its own field (meaningless for a
        team without one, `ready` False)."""
        xy = np.asarray(xy, dtype=float)
        excess = _interpolate(self.values, self.origin, self.cell, self.shape, xy[:, None, :])
        return np.hypot(xy[:, 0] - self.goal[:, 0], xy[:, 1] - self.goal[:, 1]) + excess[:, 0]
