"""Clearance along the executed path, the paper's sample check beside it, and the inter-robot
error of large teams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrcap_env.metrics import measures
from mrcap_env.metrics.episode import EpisodeTrace, summarize_episode
from mrcap_env.metrics.spec import METRIC_BY_KEY


def _dense_distance(path: np.ndarray, centres: np.ndarray, per_segment: int = 500) -> float:
    t = np.linspace(0.0, 1.0, per_segment)[:, None, None]
    points = (path[:-1][None] * (1 - t) + path[1:][None] * t).reshape(-1, 2)
    return float(np.min(np.linalg.norm(points[:, None] - centres[None], axis=-1)))


SIZES = ((2, 1), (3, 4), (21, 5), (21, 40), (50, 60))
LAYOUTS = [(seed, n, m) for seed in range(12) for n, m in SIZES]


@pytest.mark.parametrize("seed, n_samples, n_obstacles", LAYOUTS)
def test_path_distance_is_the_segments_distance(seed, n_samples, n_obstacles) -> None:
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(0.0, 1.0, (n_samples, 2)), axis=0)
    centres = rng.uniform(path.min(0) - 1, path.max(0) + 1, (n_obstacles, 2))
    along = measures.path_obstacle_distance(path, centres)
    samples = measures.min_obstacle_distance(path, centres)
    assert along <= samples + 1e-12
    dense = _dense_distance(path, centres)
    assert along <= dense + 1e-12 and along == pytest.approx(dense, abs=1e-2)
    assert measures.path_collision(path, centres) == (along < measures.SYSTEM_RADIUS_M)


BETWEEN = [
    # (path, obstacle centres): poles between two samples, a cage around the goal's approach
    ([[0, 0], [5, 0], [10, 0]], [[2.5, 0.0]]),
    ([[0, 0], [5, 0], [10, 0]], [[2.5, 0.3], [7.5, -0.3]]),
    ([[0, 0], [4, 4]], [[2.0, 2.0]]),
    ([[0, 0], [10, 0]], [[x, 0.45] for x in np.arange(1.0, 9.0, 0.5)]),
    ([[0, 0], [3, 0], [6, 0]], [[4.5 + 0.2 * math.cos(a), 0.2 * math.sin(a)]
                                for a in np.linspace(0, 2 * math.pi, 12)]),
]  # fmt: skip


@pytest.mark.parametrize("path, centres", BETWEEN)
def test_a_path_through_obstacles_between_samples_collides(path, centres) -> None:
    assert not measures.paper_collision(path, centres)  # the samples alone miss it
    assert measures.path_collision(path, centres)
    flags = measures.path_collision_flags(path, centres)
    assert measures.count_contacts(flags) >= 1


@pytest.mark.parametrize("seed, n_samples, n_obstacles", LAYOUTS)
def test_the_kinematic_count_and_flag_come_from_one_test(seed, n_samples, n_obstacles) -> None:
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(0.0, 1.0, (n_samples, 2)), axis=0)
    centres = rng.uniform(path.min(0) - 1, path.max(0) + 1, (n_obstacles, 2))
    flags = measures.path_collision_flags(path, centres)
    summary = summarize_episode(EpisodeTrace(
        times=np.arange(n_samples, dtype=float), centroid_xy=path,
        centroid_heading=np.zeros(n_samples), robot_xy=path[:, None, :], start_xy=path[0],
        goal_xy=path[-1], goal_tolerance=0.02, success=True, obstacles=centres,
    ))  # fmt: skip
    assert (summary["collisions"] > 0) == measures.path_collision(path, centres) == flags.any()
    assert summary["collisions"] == measures.count_contacts(flags)


def test_a_thin_wall_of_poles_counts_as_a_collision_in_the_table(tmp_path) -> None:
    from training.cli.main import main

    file = tmp_path / "wall.yaml"
    poles = ", ".join(f"[3.0, {y:.1f}]" for y in (-1.5, -0.9, -0.3, 0.3, 0.9, 1.5))
    file.write_text(f"goal: [6, 0]\nobstacles: [{poles}]\nplanner: {{N: 5, Ts: 2.0}}\n"
                    "checks: kinematic\n")  # fmt: skip
    out = tmp_path / "r.json"
    assert main(["simulate", str(file), "--world", "kinematic", "--json", str(out)]) == 0
    import json

    record = json.loads(out.read_text())
    assert record["collision"] is True and record["collisions"] >= 1


def test_kinematic_run_reports_both_checks(tmp_path) -> None:
    from training.cli.main import main

    file = tmp_path / "between.yaml"
    file.write_text("name: between\nstart: [0, 0, 0]\ngoal: [10, 0, 0]\n"
                    "obstacles: [[2.5, 0.0, 0.05]]\nplanner: {N: 3, Ts: 8.0}\n")  # fmt: skip
    out = tmp_path / "r.json"
    assert main(["simulate", str(file), "--json", str(out)]) == 0
    import json

    record = json.loads(out.read_text())
    assert record["collision"] is True and record["paper_collision"] is False
    assert record["collisions"] >= 1  # the count follows the flag's test, the path's
    assert record["min_obstacle_distance_m"] < 0.01 < record["paper_min_obstacle_distance_m"]
    for key in ("collision", "paper_collision", "paper_min_obstacle_distance_m"):
        assert METRIC_BY_KEY[key].group == "kinematic"


@pytest.mark.parametrize("n_robots", [2, 3, 128, 129, 1000, 10_000])
def test_inter_robot_error_of_large_teams(n_robots) -> None:
    rng = np.random.default_rng(n_robots)
    start = rng.uniform(-50, 50, (n_robots, 2))
    angle = np.linspace(0, 1.0, 20)
    rot = np.stack([np.stack([np.cos(angle), -np.sin(angle)], -1),
                    np.stack([np.sin(angle), np.cos(angle)], -1)], -2)  # fmt: skip
    rigid = np.einsum("tab,ib->tia", rot, start) + angle[:, None, None]
    assert measures.max_inter_robot_error(rigid) < 1e-9
    bent = rigid.copy()
    bent[10:, n_robots // 3] += 0.25  # one robot leaves the formation
    assert measures.max_inter_robot_error(bent) == pytest.approx(0.25, abs=0.25)
    assert measures.max_inter_robot_error(bent) > 0.05
    if n_robots > measures.ALL_PAIRS_ROBOTS:
        i, _ = measures._bounded_pairs(start)
        assert len(i) <= (measures.NEIGHBOUR_PAIRS + 1) * n_robots
