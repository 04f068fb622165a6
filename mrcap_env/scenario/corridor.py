"""Grid search for a collision-free corridor for a disc among circular obstacles."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # SciPy is imported on the first search, so `import mrcap_env` stays light
    from scipy.sparse import csr_matrix

Area = tuple[float, float, float, float]

MAX_CELLS = 250_000
"""Most grid cells of one search; a larger area gets cells larger than the requested size."""


def _free_grid(obstacles: np.ndarray, radius: float, area: Area, cell: float):
    x0, y0, x1, y1 = area
    xs = np.arange(x0, x1 + cell, cell)
    ys = np.arange(y0, y1 + cell, cell)
    free = np.ones((len(xs), len(ys)), dtype=bool)
    for ox, oy, r in np.asarray(obstacles, dtype=float).reshape(-1, 3):
        # Only the cells of the obstacle's bounding box, widened by a cell, can be blocked.
        reach = r + radius
        i0, i1 = np.searchsorted(xs, [ox - reach - cell, ox + reach + cell])
        j0, j1 = np.searchsorted(ys, [oy - reach - cell, oy + reach + cell])
        free[i0:i1, j0:j1] &= np.hypot(xs[i0:i1, None] - ox, ys[None, j0:j1] - oy) > reach
    return free


def _cells(
    x: np.ndarray, y: np.ndarray, area: Area, cell: float, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Grid cells (i, j) of positions (x, y) [m]: the nearest, clipped to the grid."""
    i = np.clip(np.rint((np.asarray(x, dtype=float) - area[0]) / cell), 0, shape[0] - 1)
    j = np.clip(np.rint((np.asarray(y, dtype=float) - area[1]) / cell), 0, shape[1] - 1)
    return i.astype(int), j.astype(int)


def _cell(xy: np.ndarray, area: Area, cell: float, shape: tuple[int, int]) -> tuple[int, int]:
    i, j = _cells(xy[0], xy[1], area, cell, shape)
    return int(i), int(j)


_MOVES = [(a, b, math.hypot(a, b)) for a in (-1, 0, 1) for b in (-1, 0, 1) if a or b]
"""The 8 grid moves (di, dj, length in cells)."""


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
    cells = shortest_cells(free, src, dst)
    if cells is None:
        return None
    points = cells.astype(float) * cell + np.array(area[:2])
    points[0], points[-1] = start_xy, goal_xy
    return _prune(points, free, area, cell)


def shortest_cells(
    free: np.ndarray, src: tuple[int, int], dst: tuple[int, int]
) -> np.ndarray | None:
    """Cells (P, 2) (i, j) of a shortest 8-connected path through `free` cells, or None.

    SciPy's Dijkstra gives every cell's distance from `src`; the path is then read back from
    `dst`, each cell's predecessor being the neighbour on a shortest path that is nearest to
    `src`, then lowest in (i, j). That is the neighbour a heap search that pops (distance, cell)
    pairs and relaxes on strict improvement settles first, so ties between equal-length paths
    resolve as in that search.
    """
    from scipy.sparse.csgraph import dijkstra

    width = free.shape[1] + 2
    bordered = np.zeros((free.shape[0] + 2, width), dtype=bool)
    bordered[1:-1, 1:-1] = free  # the blocked border spares every bounds check
    source, target = (src[0] + 1) * width + src[1] + 1, (dst[0] + 1) * width + dst[1] + 1
    distance = dijkstra(_grid_graph(bordered.ravel(), width), indices=source)
    if not np.isfinite(distance[target]):
        return None
    distance = distance.tolist()
    moves = [(a * width + b, length) for a, b, length in _MOVES]
    cells = [target]
    while (node := cells[-1]) != source:
        here = distance[node]
        cells.append(
            min((distance[node - m], node - m) for m, length in moves
                if distance[node - m] + length == here)[1]
        )  # fmt: skip
    flat = np.array(cells[::-1])
    return np.column_stack([flat // width - 1, flat % width - 1])


def _grid_graph(open_cells: np.ndarray, width: int) -> csr_matrix:
    """The 8 moves of every cell of a flat grid of `width` columns whose border is closed, as a
    sparse matrix of move lengths [cells]; a move into a closed cell is infinitely long."""
    from scipy.sparse import csr_matrix

    n = open_cells.size
    steps = np.array([a * width + b for a, b, _ in _MOVES], dtype=np.int32)
    lengths = np.array([length for _, _, length in _MOVES])
    ends = np.clip(np.arange(n, dtype=np.int32)[:, None] + steps, 0, n - 1)  # clips border cells
    weights = np.where(open_cells[ends], lengths, np.inf)
    rows = np.arange(0, weights.size + 1, 8, dtype=np.int32)
    return csr_matrix((weights.ravel(), ends.ravel(), rows), shape=(n, n))


def _farthest_visible(points: np.ndarray, i: int, free: np.ndarray, area: Area, cell: float) -> int:
    """The last j > i + 1 whose segment from point i has every sample, half a cell apart, in a
    free cell; i + 1 if none. All candidate segments are sampled in one NumPy pass."""
    a, ends = points[i], points[i + 2 :]
    if len(ends) == 0:
        return i + 1
    dx, dy = ends[:, 0] - a[0], ends[:, 1] - a[1]
    counts = np.maximum(2, np.ceil(np.hypot(dx, dy) / (0.5 * cell)) + 1).astype(int)
    inner = counts - 2  # samples strictly between the ends
    segment = np.repeat(np.arange(len(ends)), inner)
    first = np.cumsum(inner) - inner
    k = np.arange(len(segment)) - np.repeat(first, inner) + 1
    t = k * (1.0 / (counts - 1))[segment]  # as np.linspace(0, 1, count) computes it
    rows, columns = _cells(a[0] + t * dx[segment], a[1] + t * dy[segment], area, cell, free.shape)
    blocked = np.bincount(segment[~free[rows, columns]], minlength=len(ends))
    visible = np.flatnonzero(blocked == 0)
    return int(visible[-1]) + i + 2 if len(visible) else i + 1


def _prune(points: np.ndarray, free: np.ndarray, area: Area, cell: float) -> np.ndarray:
    """Line-of-sight pruning: from each kept point, jump to the farthest point in sight."""
    kept = [points[0]]
    i = 0
    while i < len(points) - 1:
        i = _farthest_visible(points, i, free, area, cell)
        kept.append(points[i])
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
