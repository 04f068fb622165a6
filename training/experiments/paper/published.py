"""The paper's published numbers and the obstacle sets of the scalability sweep.

Only numbers printed in the paper are here; where the paper leaves something open (the Fig. 4
obstacle subsets, the order of its four obstacle configurations) the choice is stated.
"""

from __future__ import annotations

from mrcap_env.scenario.presets import EXP1_PAPER_OBSTACLES

# Keys are the methods as `mrcap bench` spells them (`training.experiments.paper.core.METHODS`).

PAPER_TABLE1: dict[str, dict[str, float | bool]] = {
    "mpc-c:g": {
        "time_ms": 34.93,
        "avg_deviation_m": 0.02,
        "distance_to_goal_m": 0.003,
        "path_length_m": 9.04,
        "obstacle_free": True,
    },
    "mpc-c:gf": {
        "time_ms": 89.28,
        "avg_deviation_m": 0.02,
        "distance_to_goal_m": 0.028,
        "path_length_m": 8.99,
        "obstacle_free": False,
    },
    "mpc-p:g": {
        "time_ms": 23.95,
        "avg_deviation_m": 0.08,
        "distance_to_goal_m": 0.006,
        "path_length_m": 9.37,
        "obstacle_free": True,
    },
    "mpc-p:gf": {
        "time_ms": 55.584,
        "avg_deviation_m": 0.10,
        "distance_to_goal_m": 0.062,
        "path_length_m": 9.15,
        "obstacle_free": False,
    },
}
"""Table I (Exp 1, MPC only; MPC-C G's "obstacle free" mark is inferred: docs/design-notes.md,
"Published numbers")."""

OBSTACLE_SETS: dict[int, tuple[tuple[float, float], ...]] = {
    0: (),
    1: ((2.0, -0.4),),
    2: ((1.0, 0.4), (2.0, -0.4)),
    5: EXP1_PAPER_OBSTACLES,
    7: (*EXP1_PAPER_OBSTACLES, (-1.0, 0.5), (1.5, 0.35)),
}
"""Obstacle subsets of the Fig. 4 sweep (point obstacles, m). The paper names the counts 1, 2
and 7 but not the subsets. Choice made here (docs/design-notes.md, "Published numbers"):
1 = (2, -0.4) and 2 = (1, 0.4) + (2, -0.4) (cases with re-simulation targets), 5 = Exp 1,
7 = Exp 1 + (-1, 0.5) + (1.5, 0.35) (extras commented out in the code, timed there too)."""

PAPER_FIG4_COUNTS = (1, 2, 5, 7)
"""Obstacle counts assumed for the paper's four Fig. 4 configurations, in the order of its
percentages (assumption: ascending, the fourth being Exp 1's 5)."""

PAPER_FIG4: dict[str, dict[str, tuple[float, ...] | float]] = {
    "fg_time_saving_pct": {
        "mpc-c:g": (38.4, 37.9, 52.1, 76.1),
        "mpc-p:g": (17.1, 12.2, 23.7, 56.1),
    },
    "distance_to_goal_m": {
        "mpc-c:g": (0.003, 0.001, 0.002, 0.002),
        "mpc-p:g": (0.002, 0.006, 0.006, 0.01),
    },
    "fg_path_longer_pct": {
        "mpc-c:g": (2.99, 3.72, 7.16, 6.56),
        "mpc-p:g": (1.73, 0.81, 3.38, 3.06),
    },
    "time_growth_1_to_2_pct": {"fg": 10.1, "mpc-c:g": 9.2, "mpc-p:g": 3.95},
    "time_growth_2_to_7_pct": {"fg": 5.84, "mpc-c:g": 174.4, "mpc-p:g": 111.5},
}  # type: ignore[dict-item]
"""Fig. 4 and the Exp 1 text: per MPC method, over `PAPER_FIG4_COUNTS`."""

PAPER_TABLE3: dict[str, dict[str, float]] = {
    "fg": {
        "avg_deviation_m": 0.015,
        "max_inter_robot_error_m": 0.016,
        "path_length_m": 5.824,
        "distance_to_goal_m": 0.017,
    },
    "mpc-c:g": {
        "avg_deviation_m": 0.017,
        "max_inter_robot_error_m": 0.05,
        "path_length_m": 5.825,
        "distance_to_goal_m": 0.026,
    },
    "mpc-p:g": {
        "avg_deviation_m": 0.019,
        "max_inter_robot_error_m": 0.05,
        "path_length_m": 5.825,
        "distance_to_goal_m": 0.023,
    },
    "hqp": {"max_inter_robot_error_m": 0.017},
}
"""Table III (Gazebo, (0, 0) → (5, 3), initial path 5.831 m; HQP [5] gives only this one)."""
