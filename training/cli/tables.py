"""The text tables `mrcap` commands print, and the metrics they show."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

TABLE_KEYS = (
    ("success", "success", "{:.0%}"),
    ("distance_to_goal_m", "dist. to goal [m]", "{:.4f}"),
    ("avg_deviation_m", "avg deviation [m]", "{:.4f}"),
    ("max_inter_robot_error_m", "max inter-robot err. [m]", "{:.4f}"),
    ("path_length_m", "path length [m]", "{:.3f}"),
    ("optimization_time_s", "optimisation time [s]", "{:.4f}"),
    ("time_to_goal_s", "time to goal [s]", "{:.1f}"),
    ("collisions", "collisions", "{:.0f}"),
    ("min_clearance_m", "min clearance [m]", "{:.3f}"),
    ("peak_joint_force_n", "peak joint force [N]", "{:.2f}"),
    ("mean_lateral_slip_mps", "mean lateral slip [m/s]", "{:.2e}"),
    ("solver_failures", "solver failures", "{:.0f}"),
)
"""(key, label, format) of each metric the tables and plots show, in order."""


def format_table(summary: dict[str, dict[str, float]]) -> str:
    """A two-column text table of the summary (means over episodes, success as a rate)."""
    lines = []
    for key, label, fmt in TABLE_KEYS:
        stats = summary.get(key)
        if stats is None:
            continue
        value = stats.get("rate", stats.get("mean"))
        text = "n/a" if value is None or not math.isfinite(value) else fmt.format(value)
        lines.append(f"  {label:<26} {text:>12}")
    return "\n".join(lines)


def format_record(record: dict[str, Any]) -> str:
    """A two-column text table of one episode's metrics."""
    rows = [(k, label, fmt) for k, label, fmt in TABLE_KEYS if k in record]
    if "collision" in record:
        rows += [("min_obstacle_distance_m", "min obstacle distance [m]", "{:.3f}"),
                 ("collision", "collision (0.5 m check)", "{}"),
                 ("formation_rotations", "formation rotations", "{:d}")]  # fmt: skip
    lines = []
    for key, label, fmt in rows:
        value = record[key]
        finite = isinstance(value, bool | int) or (value is not None and np.isfinite(value))
        lines.append(f"  {label:<26} {fmt.format(value) if finite else 'n/a':>12}")
    return "\n".join(lines)


def shown_metrics(record: dict[str, Any]) -> dict[str, Any]:
    """The `TABLE_KEYS` metrics of one episode's record, by label (for a plot's legend)."""
    return {label: record[key] for key, label, _ in TABLE_KEYS if key in record}
