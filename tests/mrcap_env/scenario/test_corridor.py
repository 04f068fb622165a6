"""The corridor search: shortest grid paths, and line-of-sight pruning that keeps them clear."""

from __future__ import annotations

import heapq

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from mrcap_env.scenario import corridor
from mrcap_env.scenario.corridor import grid_path, shortest_cells


def _random_grid(seed: int, shape=(40, 30), blocked=0.3) -> np.ndarray:
    free = np.random.default_rng(seed).random(shape) > blocked
    free[0, 0] = free[-1, -1] = True
    return free


def _scipy_distance(free: np.ndarray, src, dst) -> float:
    """The 8-connected shortest distance [cells] by SciPy's own Dijkstra."""
    nx, ny = free.shape
    rows, cols, weights = [], [], []
    for i, j in zip(*np.nonzero(free), strict=True):
        for a, b, length in corridor._MOVES:
            if 0 <= i + a < nx and 0 <= j + b < ny and free[i + a, j + b]:
                rows.append(i * ny + j)
                cols.append((i + a) * ny + j + b)
                weights.append(length)
    graph = coo_matrix((weights, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()
    return float(dijkstra(graph, indices=src[0] * ny + src[1])[dst[0] * ny + dst[1]])


@pytest.mark.parametrize("seed", range(6))
def test_shortest_cells_is_a_shortest_path_through_free_cells(seed: int) -> None:
    free = _random_grid(seed)
    src, dst = (0, 0), (free.shape[0] - 1, free.shape[1] - 1)
    cells = shortest_cells(free, src, dst)
    expected = _scipy_distance(free, src, dst)
    if not np.isfinite(expected):
        assert cells is None
        return
    steps = np.diff(cells, axis=0)
    assert tuple(cells[0]) == src and tuple(cells[-1]) == dst
    assert free[cells[:, 0], cells[:, 1]].all()
    assert np.abs(steps).max() == 1 and (np.abs(steps).sum(axis=1) > 0).all()
    assert np.hypot(steps[:, 0], steps[:, 1]).sum() == pytest.approx(expected, abs=1e-9)


def _heap_search(free: np.ndarray, src, dst) -> np.ndarray | None:
    """The reference search: Dijkstra's with a heap of (distance, (i, j)), relaxing a cell only
    on a strict improvement, stopping when the goal pops."""
    cost, parent, queue = {src: 0.0}, {}, [(0.0, src)]
    while queue:
        c, (i, j) = heapq.heappop(queue)
        if (i, j) == dst:
            break
        if c > cost[(i, j)]:
            continue
        for a, b, length in corridor._MOVES:
            nxt = (i + a, j + b)
            inside = 0 <= nxt[0] < free.shape[0] and 0 <= nxt[1] < free.shape[1]
            if inside and free[nxt] and c + length < cost.get(nxt, np.inf):
                cost[nxt], parent[nxt] = c + length, (i, j)
                heapq.heappush(queue, (c + length, nxt))
    if dst not in cost:
        return None
    cells = [dst]
    while cells[-1] != src:
        cells.append(parent[cells[-1]])
    return np.array(cells[::-1])


@pytest.mark.parametrize("seed", range(40))
def test_shortest_cells_breaks_ties_as_a_heap_search_does(seed: int) -> None:
    """Open grids have many equal-length paths; the one returned is the heap search's, cell for
    cell, so the corridors do not depend on how the distances are computed."""
    rng = np.random.default_rng(seed)
    shape = tuple(rng.integers(2, 60, size=2))
    free = rng.random(shape) > (0.0 if seed % 4 == 0 else rng.uniform(0.0, 0.45))
    src, dst = tuple(rng.integers(0, shape)), tuple(rng.integers(0, shape))
    free[src] = free[dst] = True
    cells, expected = shortest_cells(free, src, dst), _heap_search(free, src, dst)
    assert (cells is None) == (expected is None)
    if expected is not None:
        assert np.array_equal(cells, expected)


@pytest.mark.parametrize("seed", range(5))
def test_free_grid_blocks_exactly_the_cells_within_reach_of_an_obstacle(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obstacles = np.column_stack([rng.uniform(-5, 5, (6, 2)), rng.uniform(0.05, 2.0, 6)])
    area, cell, radius = (-4.0, -3.0, 4.5, 3.5), 0.1, 0.6
    xs, ys = np.arange(area[0], area[2] + cell, cell), np.arange(area[1], area[3] + cell, cell)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    gaps = np.hypot(gx[..., None] - obstacles[:, 0], gy[..., None] - obstacles[:, 1])
    expected = (gaps > obstacles[:, 2] + radius).all(axis=-1)
    assert np.array_equal(corridor._free_grid(obstacles, radius, area, cell), expected)


def test_a_walled_off_goal_has_no_path() -> None:
    free = np.ones((20, 20), dtype=bool)
    free[10, :] = False
    assert shortest_cells(free, (0, 0), (19, 19)) is None
    assert grid_path(np.zeros(2), np.array([3.0, 0.0]), np.array([[3.0, 0.0, 0.5]]), 0.3,
                     (-1.0, -0.2, 4.0, 0.2)) is None  # fmt: skip


def _sees(a: np.ndarray, b: np.ndarray, free: np.ndarray, area, cell: float) -> bool:
    """The rule one sample at a time: every point half a cell apart strictly between a and b."""
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / (0.5 * cell))) + 1)
    for t in np.linspace(0.0, 1.0, n)[1:-1]:
        i, j = corridor._cell(a + t * (b - a), area, cell, free.shape)
        if not free[i, j]:
            return False
    return True


@pytest.mark.parametrize("seed", range(4))
def test_pruning_jumps_to_the_farthest_point_in_sight(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obstacles = np.column_stack([rng.uniform(1, 7, 8), rng.uniform(-2, 2, 8), np.full(8, 0.3)])
    start, goal, radius, cell = np.array([0.0, 0.0]), np.array([8.0, 0.5]), 0.4, 0.1
    area = (-2.0, -4.0, 10.0, 4.0)
    free = corridor._free_grid(obstacles, radius, area, cell)
    cells = shortest_cells(free, corridor._cell(start, area, cell, free.shape),
                           corridor._cell(goal, area, cell, free.shape))  # fmt: skip
    points = cells * cell + np.array(area[:2])
    i = 0
    while i < len(points) - 1:
        j = corridor._farthest_visible(points, i, free, area, cell)
        assert j == i + 1 or _sees(points[i], points[j], free, area, cell)
        assert not any(_sees(points[i], points[k], free, area, cell)
                       for k in range(j + 1, len(points)))  # fmt: skip
        i = j
    path = grid_path(start, goal, obstacles, radius, area, cell)
    assert np.array_equal(path[0], start) and np.array_equal(path[-1], goal)
    centres = obstacles[:, :2]
    for a, b in zip(path[:-1], path[1:], strict=True):
        samples = a + np.linspace(0, 1, 50)[:, None] * (b - a)
        gaps = np.hypot(*(samples[:, None] - centres[None]).transpose(2, 0, 1))
        assert gaps.min() > radius + 0.3 - cell
