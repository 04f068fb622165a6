"""Tests for `mrcap_env.metrics`: the metric table, and the episode metrics on hand-made
trajectories with hand-computed values."""

from __future__ import annotations

import ast
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcap_env.metrics import episode as metrics
from mrcap_env.metrics import measures, spec
from mrcap_env.metrics.episode import (
    SUMMARY_KEYS,
    EpisodeTrace,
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
    path_length,
    peak_joint_force,
    summarize_episode,
    summarize_many,
    time_to_goal,
)


@pytest.mark.parametrize(
    "path", sorted(Path(metrics.__file__).parent.glob("*.py")), ids=lambda p: p.name
)
def test_metrics_modules_import_only_numpy_stdlib_and_each_other(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    modules = {alias.name for n in ast.walk(tree) if isinstance(n, ast.Import) for alias in n.names}
    modules |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    outside = {m.split(".")[0] for m in modules if not m.startswith("mrcap_env.metrics")}
    assert outside - {"numpy", "__future__"} <= set(sys.stdlib_module_names)


SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]])


# --------------------------------------------------------------------------- deviation, length


def test_square_path_length_and_path_deviation() -> None:
    assert path_length(SQUARE) == pytest.approx(4.0)
    # Distances to the segment (0,0)→(1,0): 0, 0, 1, 1, 0.
    assert average_deviation_from_path(SQUARE, [0.0, 0.0], [1.0, 0.0]) == pytest.approx(0.4)


def test_straight_line_with_known_offset() -> None:
    x = np.linspace(-2.0, 7.0, 21)
    reference = np.column_stack([x, np.zeros_like(x)])
    centroid = reference + [0.0, 0.3]
    assert average_deviation_indexed(centroid, reference) == pytest.approx(0.3)
    assert average_deviation_from_path(centroid, [-2.0, 0.0], [7.0, 0.0]) == pytest.approx(0.3)
    assert path_length(centroid) == pytest.approx(9.0)
    assert distance_to_goal(centroid[-1], [7.0, 0.0]) == pytest.approx(0.3)


def test_indexed_deviation_counts_lag_but_path_deviation_does_not() -> None:
    reference = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    centroid = np.array([[0.0, 0.0], [0.5, 0.0], [1.5, 0.0]])
    assert average_deviation_indexed(centroid, reference) == pytest.approx(1.0 / 3.0)
    assert average_deviation_from_path(centroid, [0.0, 0.0], [2.0, 0.0]) == 0.0


def test_path_deviation_measures_to_segment_ends_not_infinite_line() -> None:
    centroid = np.array([[-1.0, 0.0], [2.0, 0.0]])
    assert average_deviation_from_path(centroid, [0.0, 0.0], [1.0, 0.0]) == pytest.approx(1.0)
    # Degenerate segment: distance to the point.
    assert average_deviation_from_path([[3.0, 4.0]], [0.0, 0.0], [0.0, 0.0]) == pytest.approx(5.0)


def test_exp2_straight_line_length_matches_table3_initial_path() -> None:
    # (0,0)→(5,3) has length √34 = 5.831 m (Table III "initial path").
    xy = np.linspace([0.0, 0.0], [5.0, 3.0], 21)
    assert path_length(xy) == pytest.approx(math.sqrt(34.0))
    assert path_length(xy[:1]) == 0.0


# --------------------------------------------------------------------------- inter-robot error


def _drifting_robots(n_steps: int = 5) -> np.ndarray:
    """Robot 0 fixed at the origin, robot 1 drifts +0.1 m/step along x, robot 2 fixed at (0,1)."""
    t = np.arange(n_steps, dtype=float)
    xy = np.zeros((n_steps, 3, 2))
    xy[:, 1, 0] = 1.0 + 0.1 * t
    xy[:, 2, 1] = 1.0
    return xy


def test_two_robots_drift_apart_by_known_amount() -> None:
    xy = _drifting_robots()
    # Pair (0,1) grows by 0.4; pair (1,2) by √(1.4² + 1) − √2 ≈ 0.306; pair (0,2) by 0.
    assert max_inter_robot_error(xy) == pytest.approx(0.4)
    assert max_inter_robot_error(xy[:, :2]) == pytest.approx(0.4)
    assert max_inter_robot_error(xy[:, [0, 2]]) == pytest.approx(0.0, abs=1e-15)


def test_inter_robot_error_respects_alive_mask() -> None:
    xy = _drifting_robots()
    alive = np.ones((5, 3), dtype=bool)
    alive[4, 1] = False
    xy[4, 1] = np.nan  # a removed robot's position is meaningless
    assert max_inter_robot_error(xy, alive) == pytest.approx(0.3)
    # A robot absent at t = 0 has no reference distance, so its pairs never count.
    alive[:] = True
    alive[0, 1] = False
    assert max_inter_robot_error(_drifting_robots(), alive) == pytest.approx(0.0, abs=1e-15)


def test_inter_robot_error_without_pairs_is_nan() -> None:
    assert math.isnan(max_inter_robot_error(np.zeros((4, 1, 2))))
    assert math.isnan(max_inter_robot_error(np.zeros((4, 2, 2)), np.zeros((4, 2), dtype=bool)))


def _brute_force_inter_robot_error(xy: np.ndarray) -> float:
    d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    return float(np.max(np.abs(d - d[0])))


def test_inter_robot_error_chunking_matches_brute_force(monkeypatch: pytest.MonkeyPatch) -> None:
    xy = np.random.default_rng(0).normal(size=(37, 9, 2))
    expected = _brute_force_inter_robot_error(xy)
    assert max_inter_robot_error(xy) == pytest.approx(expected)
    monkeypatch.setattr(measures, "_PAIR_CHUNK_ELEMENTS", 50)  # 36 pairs: one step per chunk
    assert max_inter_robot_error(xy) == pytest.approx(expected)


def test_inter_robot_error_scales_to_128_robots() -> None:
    n_steps, n_robots = 2000, 128
    angles = np.linspace(0.0, 2.0 * np.pi, n_robots, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    xy = (
        np.broadcast_to(ring, (n_steps, n_robots, 2))
        + np.linspace(0.0, 5.0, n_steps)[:, None, None]
    )
    xy = xy.copy()
    xy[-1, 0] += [0.02, 0.0]  # robot 0 slips 2 cm outward at the last step
    assert max_inter_robot_error(xy) == pytest.approx(0.02, abs=1e-9)


# --------------------------------------------------------------------------- obstacles, headings


def test_obstacle_distance_and_paper_collision() -> None:
    centroid = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    obstacles = np.array([[1.0, 0.4, 0.1], [5.0, 5.0, 0.1]])
    assert min_obstacle_distance(centroid, obstacles) == pytest.approx(0.4)
    assert min_obstacle_distance(centroid, obstacles[:, :2]) == pytest.approx(0.4)
    assert paper_collision(centroid, obstacles)
    # Exp 1's 0.503 m clearance is obstacle-free at the 0.5 m check; exactly 0.5 is not inside.
    assert not paper_collision(centroid, [[1.0, 0.503]])
    assert not paper_collision(centroid, [[1.0, 0.5]])
    assert paper_collision(centroid, [[1.0, 0.503]], system_radius=0.75)
    assert collision_flags(centroid, obstacles).tolist() == [False, True, False]


def test_no_obstacles() -> None:
    centroid = np.zeros((3, 2))
    for empty in (np.empty((0, 3)), np.empty((0, 2)), []):
        assert min_obstacle_distance(centroid, empty) == math.inf
        assert not paper_collision(centroid, empty)


def test_formation_rotations_wrap_around_pi() -> None:
    # 179.4° → −179.4° is a 0.1 rad turn, not −6.18 rad.
    assert formation_rotations([math.pi - 0.05, -math.pi + 0.05]) == 0
    # 3.0 → −3.0 rad is +0.283 rad once wrapped: above 10°.
    assert formation_rotations([3.0, -3.0]) == 1
    # A full turn is no turn; the 0.2 rad step counts.
    assert formation_rotations([0.0, 0.2, 0.2, 0.2 + 2.0 * math.pi]) == 1
    assert formation_rotations([0.0, 0.1, 0.0, -0.1]) == 0
    assert formation_rotations([0.0, 0.1, 0.0, -0.1], threshold=0.05) == 3


def test_formation_rotations_exp2_first_step() -> None:
    # Exp 2 rotates once, by atan2(3, 5) = 30.96°, at k = 0 (a re-simulation target).
    heading = np.full(21, math.atan2(3.0, 5.0))
    heading[0] = 0.0
    assert formation_rotations(heading) == 1


# --------------------------------------------------------------------------- time, physics


def test_time_to_goal() -> None:
    times = [0.0, 0.5, 1.0, 1.5]
    distances = [3.0, 2.0, 0.05, 0.01]
    assert time_to_goal(times, distances, tolerance=0.1) == 1.0
    assert time_to_goal(times, distances, tolerance=2.0) == 0.5  # inclusive
    assert math.isnan(time_to_goal(times, distances, tolerance=0.001))


def test_physics_metrics() -> None:
    assert mean_lateral_slip([[0.1, -0.3], [np.nan, 0.2]]) == pytest.approx(0.2)
    assert peak_joint_force([[1.0, -5.0], [3.0, np.nan]]) == 5.0
    assert math.isnan(peak_joint_force([[np.nan]]))
    assert min_clearance([0.5, 0.2, 0.3]) == 0.2
    assert min_clearance([]) == math.inf


def test_count_contacts_counts_rising_edges() -> None:
    assert count_contacts([0, 1, 1, 0, 1, 0, 0, 1, 1, 1]) == 3
    assert count_contacts([True, True, False]) == 1  # a contact at t = 0 counts
    assert count_contacts(np.zeros(5, dtype=bool)) == 0
    per_pair = np.array([[1, 0], [1, 1], [0, 1], [1, 0]], dtype=bool)
    assert count_contacts(per_pair) == 3  # column 0: t = 0 and t = 3; column 1: t = 1


# --------------------------------------------------------------------------- shape errors


SHAPE_ERRORS: list[tuple[Callable[[], Any], str]] = [
    (lambda: average_deviation_indexed(np.zeros((3, 2)), np.zeros((4, 2))), "reference_xy"),
    (lambda: average_deviation_indexed(np.zeros((3, 3)), np.zeros((3, 3))), "centroid_xy"),
    (lambda: average_deviation_from_path(np.zeros((3, 2)), [0.0], [1.0, 0.0]), "start_xy"),
    (lambda: path_length(np.zeros(3)), "xy"),
    (lambda: path_length(np.zeros((0, 2))), "xy"),
    (lambda: distance_to_goal([0.0, 0.0, 0.0], [0.0, 0.0]), "final_xy"),
    (lambda: max_inter_robot_error(np.zeros((3, 2))), "robot_xy"),
    (lambda: max_inter_robot_error(np.zeros((3, 2, 2)), np.ones((3, 3), bool)), "alive"),
    (lambda: min_obstacle_distance(np.zeros((3, 2)), np.zeros((2, 4))), "obstacles"),
    (lambda: formation_rotations(np.zeros((3, 1))), "centroid_heading"),
    (lambda: time_to_goal([0.0, 1.0], [1.0], 0.1), "distances_to_goal"),
    (lambda: mean_lateral_slip(np.zeros(3)), "lateral_speed"),
    (lambda: peak_joint_force(np.zeros(3)), "joint_force"),
    (lambda: min_clearance(np.zeros((3, 1))), "clearance"),
    (lambda: count_contacts(np.zeros((3, 1, 1))), "contact_flags"),
]


@pytest.mark.parametrize(("call", "field"), SHAPE_ERRORS)
def test_shape_errors_name_the_field(call: Callable[[], Any], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        call()


# --------------------------------------------------------------------------- episode summary


def _trace(**overrides: Any) -> EpisodeTrace:
    """Exp 1 geometry, (−2,0)→(7,0), N = 20, executed exactly along the reference."""
    n = 21
    reference = np.linspace([-2.0, 0.0], [7.0, 0.0], n)
    offsets = np.array([[0.3, 0.3], [-0.3, 0.3], [-0.3, -0.3], [0.3, -0.3]])
    fields: dict[str, Any] = {
        "times": np.arange(n) * 32.0,
        "centroid_xy": reference,
        "centroid_heading": np.zeros(n),
        "robot_xy": reference[:, None, :] + offsets,
        "start_xy": reference[0],
        "goal_xy": reference[-1],
        "goal_tolerance": 0.05,
        "success": True,
        "optimization_time_s": 0.02,
        "reference_xy": reference,
        "obstacles": np.array([[1.0, 0.4, 0.1], [2.0, -0.4, 0.1]]),
    }
    fields.update(overrides)
    return EpisodeTrace(**fields)


def test_summarize_episode_kinematic_run() -> None:
    summary = summarize_episode(_trace())
    assert tuple(summary) == SUMMARY_KEYS
    assert summary["success"] is True
    assert summary["avg_deviation_m"] == 0.0
    assert summary["path_length_m"] == pytest.approx(9.0)
    assert summary["distance_to_goal_m"] == 0.0
    assert summary["max_inter_robot_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert summary["time_to_goal_s"] == 20 * 32.0
    assert summary["optimization_time_s"] == 0.02
    # Without contact flags the kinematic world's check applies to the path: the samples
    # r_7 = (1.15, 0) and r_9 = (2.05, 0) are within 0.5 m of (1, 0.4) and (2, -0.4), r_8 is
    # not, but the segments to r_8, r_9 and r_10 are, so one contact lasts from r_7 to r_10.
    assert summary["collisions"] == 1
    for key in ("min_clearance_m", "peak_joint_force_n", "mean_lateral_slip_mps"):
        assert math.isnan(summary[key])
    assert all(type(v) in (bool, int, float) for v in summary.values())
    assert json.loads(json.dumps(summary)).keys() == summary.keys()


def test_summarize_episode_physics_trace() -> None:
    n = 21
    joint_force = np.full((n, 4), 2.0)
    joint_force[10, 3] = 50.0  # robot 3 is dead at step 10: ignored
    alive = np.ones((n, 4), dtype=bool)
    alive[10:, 3] = False
    centroid = np.linspace([-2.0, 0.0], [7.0, 0.0], n) + [0.0, 0.1]
    summary = summarize_episode(
        _trace(
            centroid_xy=centroid,
            reference_xy=None,
            alive=alive,
            contacts=np.array([0] * 5 + [1, 1, 0] + [0] * 10 + [1, 1, 1], dtype=bool),
            clearance=np.linspace(1.0, 0.1, n),
            joint_force=joint_force,
            lateral_speed=np.full((n, 4), -0.01),
            success=np.bool_(False),
        )
    )
    assert summary["success"] is False
    assert summary["avg_deviation_m"] == pytest.approx(0.1)
    assert summary["distance_to_goal_m"] == pytest.approx(0.1)
    assert math.isnan(summary["time_to_goal_s"])  # 0.1 m off, tolerance 0.05 m
    assert summary["collisions"] == 2
    assert summary["min_clearance_m"] == pytest.approx(0.1)
    assert summary["peak_joint_force_n"] == 2.0
    assert summary["mean_lateral_slip_mps"] == pytest.approx(0.01)


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"centroid_xy": np.zeros((20, 2))}, "centroid_xy"),
        ({"centroid_heading": np.zeros((21, 1))}, "centroid_heading"),
        ({"robot_xy": np.zeros((21, 4, 3))}, "robot_xy"),
        ({"alive": np.ones((21, 3), dtype=bool)}, "alive"),
        ({"reference_xy": np.zeros((20, 2))}, "reference_xy"),
        ({"obstacles": np.zeros((2, 4))}, "obstacles"),
        ({"clearance": np.zeros(20)}, "clearance"),
        ({"contacts": np.zeros((20, 2), dtype=bool)}, "contacts"),
        ({"joint_force": np.zeros((21, 3))}, "joint_force"),
        ({"lateral_speed": np.zeros(21)}, "lateral_speed"),
        ({"goal_xy": np.zeros(3)}, "goal_xy"),
        ({"times": np.arange(21.0)[::-1]}, "times"),
        ({"goal_tolerance": -1.0}, "goal_tolerance"),
        ({"optimization_time_s": -1.0}, "optimization_time_s"),
        ({"success": 1}, "success"),
    ],
)
def test_episode_trace_validation_names_the_field(overrides: dict[str, Any], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        _trace(**overrides)


def test_summarize_many() -> None:
    base = summarize_episode(_trace())
    records = [
        {**base, "path_length_m": 1.0, "time_to_goal_s": 10.0, "success": True},
        {**base, "path_length_m": 2.0, "time_to_goal_s": math.nan, "success": False},
        {**base, "path_length_m": 3.0, "time_to_goal_s": 30.0, "success": True},
    ]
    out = summarize_many(records)
    assert out.keys() == base.keys()
    assert out["success"] == {"rate": pytest.approx(2.0 / 3.0), "n": 3}
    assert out["path_length_m"] == {
        "mean": 2.0,
        "std": pytest.approx(math.sqrt(2.0 / 3.0)),
        "median": 2.0,
        "min": 1.0,
        "max": 3.0,
        "n": 3,
    }
    assert out["time_to_goal_s"]["mean"] == 20.0  # the "never" episode is left out
    assert out["time_to_goal_s"]["n"] == 2
    assert out["min_clearance_m"]["n"] == 0 and math.isnan(out["min_clearance_m"]["mean"])
    json.dumps(out)
    with pytest.raises(ValueError, match="records"):
        summarize_many([])
    with pytest.raises(ValueError, match="records"):
        summarize_many([base, {"success": True}])


# --------------------------------------------------------------------------- invariance


coordinate = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@given(
    data=st.data(),
    n_steps=st.integers(2, 8),
    n_robots=st.integers(2, 4),
    angle=st.floats(-math.pi, math.pi),
    shift=st.tuples(coordinate, coordinate),
)
def test_metrics_invariant_under_rigid_motion(
    data: st.DataObject, n_steps: int, n_robots: int, angle: float, shift: tuple[float, float]
) -> None:
    def points(*shape: int) -> np.ndarray:
        flat = data.draw(st.lists(coordinate, min_size=math.prod(shape), max_size=math.prod(shape)))
        return np.array(flat).reshape(shape)

    centroid, reference, robots = (
        points(n_steps, 2),
        points(n_steps, 2),
        points(n_steps, n_robots, 2),
    )
    start, goal = points(2), points(2)
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])

    def move(xy: np.ndarray) -> np.ndarray:
        return xy @ rotation.T + np.array(shift)

    def all_metrics(c: np.ndarray, r: np.ndarray, p: np.ndarray, s: np.ndarray, g: np.ndarray):
        return [
            average_deviation_indexed(c, r),
            average_deviation_from_path(c, s, g),
            path_length(c),
            max_inter_robot_error(p),
            distance_to_goal(c[-1], g),
        ]

    before = all_metrics(centroid, reference, robots, start, goal)
    after = all_metrics(move(centroid), move(reference), move(robots), move(start), move(goal))
    assert after == pytest.approx(before, rel=1e-9, abs=1e-9)


# --------------------------------------------------------------------------- the metric table

UNIT_SUFFIXES = {"_m": "m", "_s": "s", "_n": "N", "_mps": "m/s", "_ms": "ms"}


def test_metric_keys_are_unique_and_found_by_metric() -> None:
    keys = [m.key for m in spec.METRICS]
    assert len(keys) == len(set(keys))
    assert all(spec.metric(k).key == k for k in keys)
    with pytest.raises(KeyError, match="unknown metric 'no_such_metric'"):
        spec.metric("no_such_metric")


@pytest.mark.parametrize("m", spec.METRICS, ids=lambda m: m.key)
def test_a_unit_suffix_of_the_key_matches_the_unit(m: spec.MetricSpec) -> None:
    suffix = next((s for s in UNIT_SUFFIXES if m.key.endswith(s)), None)
    if suffix is not None:
        assert m.unit == UNIT_SUFFIXES[suffix]
    assert m.label == (f"{m.name} [{m.unit}]" if m.unit else m.name)
    assert m.description.endswith(".") and "\n" not in m.description


def test_metrics_are_in_group_order() -> None:
    order = [spec.GROUPS.index(m.group) for m in spec.METRICS]
    assert order == sorted(order)


def test_summarize_episode_returns_exactly_the_episode_group() -> None:
    for trace in (
        _trace(),
        _trace(reference_xy=None, contacts=np.zeros(21, bool), clearance=np.ones(21)),
    ):
        assert tuple(summarize_episode(trace)) == spec.group_keys("episode") == SUMMARY_KEYS


def test_summaries_format_with_their_spec() -> None:
    summary = summarize_episode(_trace())
    for key, value in summary.items():
        finite = not (isinstance(value, float) and not math.isfinite(value))
        assert (spec.metric(key).format(value) != "n/a") == finite
    assert spec.metric("success").format(0.5) == "50%"
    assert spec.metric("collision").format(False) == "False"
    assert spec.metric("time_to_goal_s").format(None, missing="-") == "-"


def test_world_keys_and_table_rows_follow_the_table() -> None:
    for world in spec.WORLDS:
        keys = spec.world_keys(world)
        assert keys[: len(SUMMARY_KEYS)] == SUMMARY_KEYS
        assert keys == tuple(m.key for m in spec.METRICS if world in m.worlds)
    assert "wall_time_s" not in spec.world_keys("kinematic")
    assert "collision" not in spec.world_keys("physics")
    rows = spec.table_rows(["success", "solver_failures", "steps"])
    assert rows == (
        ("success", "success", "{:.0%}"),
        ("solver_failures", "solver failures", "{:.0f}"),
    )
    with pytest.raises(ValueError, match="world must be one of"):
        spec.world_keys("gazebo")
    with pytest.raises(ValueError, match="groups must be among"):
        spec.group_keys("episodes")


def test_return_metrics_name_every_reward_term() -> None:
    from mrcap_env.envs.transport import REWARD_TERMS

    returns = [k for k in spec.group_keys("return") if k != "episode_return"]
    assert returns == [f"return_{t}" for t in REWARD_TERMS]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [("group", "paper", "group must be one of"), ("better", "up", "better must be"),
     ("worlds", ("gazebo",), "worlds must be among")],
)  # fmt: skip
def test_a_bad_metric_spec_raises_naming_the_key(field: str, value: Any, message: str) -> None:
    fields = dict(key="k_m", name="k", unit="m", fmt="{}", description="K.", group="episode")
    with pytest.raises(ValueError, match=f"k_m: {message}"):
        spec.MetricSpec(**{**fields, field: value})


def test_the_markdown_reference_lists_every_metric_once() -> None:
    lines = spec.markdown_reference().splitlines()
    assert lines[0].startswith("| key | unit |")
    assert [line.split("`")[1] for line in lines[2:]] == [m.key for m in spec.METRICS]


def test_docs_metrics_md_shows_the_table() -> None:
    page = Path(__file__).parents[2] / "docs" / "metrics.md"
    assert spec.markdown_reference() in page.read_text(encoding="utf-8")
