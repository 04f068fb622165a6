"""The corridor search: shortest grid paths, and line-of-sight pruning that keeps them clear."""

from __future__ import annotations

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
