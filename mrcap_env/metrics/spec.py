"""Every metric of an episode record, declared once: key, unit, label, format, meaning.

`METRICS` is the one table. The episode summary (`summarize_episode`), the `mrcap evaluate`
and `mrcap simulate` tables, the sweep's metric columns and the metric reference in the docs
(`markdown_reference`) read it; the scoreboard and the paper's tables check the keys they show
against it. To add a metric: add its `MetricSpec` here (in the group of the record that
computes it) and compute it there (`summarize_episode` for the `episode` group).

Groups, in table order:

- ``episode``: `summarize_episode`, every world and policy.
- ``run``: what a run adds to its summary (`run_episode` in the physics world, the pure
  kinematic simulation).
- ``kinematic``: the pure kinematic simulation only (the paper's own checks).
- ``return``: a physics sweep trial's return under the trial's reward weights, and each reward
  term summed unweighted (one ``return_<term>`` per term of `TransportEnv`'s reward).
- ``bench``: a run of the paper's tables (`mrcap bench`).
- ``timing``: the scoreboard's per-step policy timing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "GROUPS",
    "METRICS",
    "METRIC_BY_KEY",
    "WORLDS",
    "MetricSpec",
    "group_keys",
    "markdown_reference",
    "metric",
    "table_rows",
    "world_keys",
]

GROUPS = ("episode", "run", "kinematic", "return", "bench", "timing")
"""The records that compute metrics, in table order (see the module docstring)."""

WORLDS = ("kinematic", "physics")
"""The worlds a sweep trial runs in; each has its own metric columns."""


@dataclass(frozen=True, kw_only=True)
class MetricSpec:
    """One metric of an episode record.

    Attributes:
        key: The record's key; SI unit suffix (``_m``, ``_s``, ``_n``, ``_mps``) where it has one.
        name: Short human name, without the unit (e.g. "dist. to goal").
        unit: Unit symbol ("m", "s", "N", "m/s", "ms"); "" for counts, flags and rates.
        fmt: `str.format` template of one value (e.g. "{:.4f}"; "{:.0%}" for a rate).
        description: One line: what is measured and how; what NaN means if it can be NaN.
        group: The record that computes it, one of `GROUPS`.
        better: "lower", "higher" or "" (no preferred direction).
        worlds: The sweep worlds whose trial records carry it as a column.
        table: Shown in the `mrcap evaluate` / `mrcap simulate` text tables.
    """

    key: str
    name: str
    unit: str
    fmt: str
    description: str
    group: str
    better: str = ""
    worlds: tuple[str, ...] = WORLDS
    table: bool = False

    def __post_init__(self) -> None:
        if self.group not in GROUPS:
            raise ValueError(f"{self.key}: group must be one of {GROUPS}, got {self.group!r}")
        if self.better not in ("lower", "higher", ""):
            raise ValueError(f"{self.key}: better must be lower, higher or '', got {self.better!r}")
        unknown = set(self.worlds) - set(WORLDS)
        if unknown:
            raise ValueError(f"{self.key}: worlds must be among {WORLDS}, got {sorted(unknown)}")

    @property
    def label(self) -> str:
        """Name and unit, e.g. "dist. to goal [m]" (the name alone without a unit)."""
        return f"{self.name} [{self.unit}]" if self.unit else self.name

    def format(self, value: Any, missing: str = "n/a") -> str:
        """`value` with `fmt`; `missing` for None, NaN or an infinity."""
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return missing
        return self.fmt.format(value)


def _spec(key: str, name: str, unit: str, fmt: str, description: str, **kw: Any) -> MetricSpec:
    return MetricSpec(key=key, name=name, unit=unit, fmt=fmt, description=description, **kw)


_EPISODE = dict(group="episode", table=True)
_KINEMATIC = dict(group="kinematic", worlds=("kinematic",))
_RETURN = dict(group="return", worlds=("physics",))
_BENCH = dict(group="bench", worlds=(), better="lower")
_TIMING = dict(group="timing", worlds=(), better="lower")

METRICS: tuple[MetricSpec, ...] = (
    # episode: summarize_episode, in this order
    _spec("success", "success", "", "{:.0%}",
          "The environment's verdict: the goal was reached within its tolerance "
          "(a rate over episodes).", better="higher", **_EPISODE),
    _spec("distance_to_goal_m", "dist. to goal", "m", "{:.4f}",
          "Distance of the last centroid sample to the goal.", better="lower", **_EPISODE),
    _spec("avg_deviation_m", "avg deviation", "m", "{:.4f}",
          "Mean distance of the centroid to the reference, index by index (kinematic runs), "
          "else to the straight start-goal segment.", better="lower", **_EPISODE),
    _spec("max_inter_robot_error_m", "max inter-robot err.", "m", "{:.4f}",
          "Largest change of any inter-robot distance from its initial value, over pairs "
          "alive at both times (NaN: no such pair).", better="lower", **_EPISODE),
    _spec("path_length_m", "path length", "m", "{:.3f}",
          "Length of the centroid's polyline.", better="lower", **_EPISODE),
    _spec("optimization_time_s", "optimisation time", "s", "{:.4f}",
          "Total solver wall-clock time over the episode (kinematic runs: the whole plan "
          "loop).", better="lower", **_EPISODE),
    _spec("time_to_goal_s", "time to goal", "s", "{:.1f}",
          "First time the centroid is within the goal tolerance (NaN: never).",
          better="lower", **_EPISODE),
    _spec("collisions", "collisions", "", "{:.0f}",
          "Contact onsets (a contact lasting many steps counts once); in the kinematic world, "
          "onsets of the executed centroid path (the segment to each plan sample) coming "
          "strictly within 0.5 m of an obstacle centre, the test of `collision`.",
          better="lower", **_EPISODE),
    _spec("min_clearance_m", "min clearance", "m", "{:.3f}",
          "Smallest surface clearance between the robots or payload and an obstacle "
          "(NaN: not measured).", better="higher", **_EPISODE),
    _spec("peak_joint_force_n", "peak joint force", "N", "{:.2f}",
          "Largest robot-payload joint force of a live robot (NaN: not measured).",
          better="lower", **_EPISODE),
    _spec("mean_lateral_slip_mps", "mean lateral slip", "m/s", "{:.2e}",
          "Mean absolute sideways speed of the live robots (NaN: not measured).",
          better="lower", **_EPISODE),
    # run: what a physics rollout or a kinematic run adds
    _spec("steps", "steps", "", "{:d}",
          "Steps of the episode (env steps; plan steps in the kinematic world).", group="run"),
    _spec("sim_time_s", "simulated time", "s", "{:.2f}",
          "Simulated time at the last sample.", group="run"),
    _spec("wall_time_s", "wall time", "s", "{:.2f}",
          "Wall-clock time of the whole rollout.", group="run", worlds=("physics",),
          better="lower"),
    _spec("solver_failures", "solver failures", "", "{:.0f}",
          "Planner calls that failed (the policy then returned a safe action).",
          group="run", better="lower", table=True),
    _spec("solver_plans", "solver plans", "", "{:d}",
          "Planner calls.", group="run"),
    _spec("truncated", "truncated", "", "{}",
          "The episode hit its time limit.", group="run", better="lower"),
    # kinematic: the pure simulation's own checks
    _spec("min_obstacle_distance_m", "min obstacle distance", "m", "{:.3f}",
          "Smallest distance of the executed centroid path (the straight segments between "
          "the plan samples, along which the centroid moves) to an obstacle centre (inf: no "
          "obstacle).", better="higher", table=True, **_KINEMATIC),
    _spec("collision", "collision (0.5 m check)", "", "{}",
          "Some point of the executed centroid path (segments, not only samples) is strictly "
          "within 0.5 m of an obstacle centre, i.e. `collisions` > 0; sweeps accept on "
          "this one.", better="lower",
          table=True, **_KINEMATIC),
    _spec("paper_collision", "collision (paper's sample check)", "", "{}",
          "The paper's check, for Table I: some of the N + 1 centroid samples is strictly "
          "within 0.5 m of an obstacle centre (a path between two samples is not checked).",
          better="lower", **_KINEMATIC),
    _spec("paper_min_obstacle_distance_m", "min sample obstacle distance", "m", "{:.3f}",
          "Smallest distance of a centroid sample to an obstacle centre, the paper's "
          "clearance (inf: no obstacle).", better="higher", **_KINEMATIC),
    _spec("formation_rotations", "formation rotations", "", "{:d}",
          "Plan steps whose centroid heading changes by more than 10 degrees.", table=True,
          **_KINEMATIC),
    _spec("solve_time_s", "solve time", "s", "{:.4f}",
          "The planner calls' summed wall-clock time.", better="lower", **_KINEMATIC),
    _spec("solver_iterations", "solver iterations", "", "{:d}",
          "LM iterations (factor graph) or objective evaluations (MPC), summed over the run.",
          **_KINEMATIC),
    # return: a physics sweep trial under its reward weights
    _spec("episode_return", "episode return", "", "{:.3f}",
          "Sum of the weighted rewards over the episode.", better="higher", **_RETURN),
    _spec("return_progress", "progress return", "", "{:.3f}",
          "Sum of the unweighted `progress` reward term over the episode.", **_RETURN),
    _spec("return_collision", "collision return", "", "{:.3f}",
          "Sum of the unweighted `collision` reward term over the episode.", **_RETURN),
    _spec("return_joint_stress", "joint stress return", "", "{:.3f}",
          "Sum of the unweighted `joint_stress` reward term over the episode.", **_RETURN),
    _spec("return_effort", "effort return", "", "{:.3f}",
          "Sum of the unweighted `effort` reward term over the episode.", **_RETURN),
    _spec("return_success", "success return", "", "{:.3f}",
          "Sum of the unweighted `success` reward term over the episode.", **_RETURN),
    _spec("return_geodesic", "geodesic return", "m", "{:.3f}",
          "Sum of the unweighted `geodesic` reward term over the episode: the decrease of the "
          "geodesic distance to the goal (0 unless `reward.geodesic` is set).", **_RETURN),
    # bench: a paper-table run (`mrcap bench`), times as the median over repeats
    _spec("time_ms", "optimisation time", "ms", "{:.2f}",
          "Wall-clock time of the whole plan loop (plan, robot commands, motion) in the "
          "kinematic tables; the planners' summed solve time in the closed-loop ones.", **_BENCH),
    _spec("solve_ms", "solve time", "ms", "{:.2f}",
          "The planner calls alone, summed over the run.", **_BENCH),
    _spec("obstacle_free", "obstacle free", "", "{}",
          "No centroid sample within 0.5 m of an obstacle centre (the negation of "
          "`paper_collision`; the paper's Table I).", worlds=(), group="bench",
          better="higher"),
    # timing: the scoreboard's per-step policy time
    _spec("policy_ms_per_step", "policy time per step", "ms", "{:.3f}",
          "Mean wall-clock time of one policy call.", **_TIMING),
    _spec("policy_max_ms_per_step", "max policy time per step", "ms", "{:.1f}",
          "Longest policy call.", **_TIMING),
)  # fmt: skip
"""Every metric, grouped by the record that computes it (`GROUPS` order)."""

METRIC_BY_KEY: dict[str, MetricSpec] = {m.key: m for m in METRICS}
"""`METRICS` by key."""


def metric(key: str) -> MetricSpec:
    """The spec of `key`; KeyError if no metric has that key."""
    try:
        return METRIC_BY_KEY[key]
    except KeyError:
        raise KeyError(f"unknown metric {key!r}: not in mrcap_env.metrics.spec.METRICS") from None


def group_keys(*groups: str) -> tuple[str, ...]:
    """Keys of the metrics in `groups`, in table order."""
    unknown = set(groups) - set(GROUPS)
    if unknown:
        raise ValueError(f"groups must be among {GROUPS}, got {sorted(unknown)}")
    return tuple(m.key for m in METRICS if m.group in groups)


def world_keys(world: str) -> tuple[str, ...]:
    """The metric columns of a sweep trial in `world`, in table order."""
    if world not in WORLDS:
        raise ValueError(f"world must be one of {WORLDS}, got {world!r}")
    return tuple(m.key for m in METRICS if world in m.worlds)


def table_rows(keys: Iterable[str] | None = None) -> tuple[tuple[str, str, str], ...]:
    """(key, label, fmt) of the text-table metrics, in table order; only `keys` if given."""
    wanted = None if keys is None else set(keys)
    return tuple(
        (m.key, m.label, m.fmt) for m in METRICS if m.table and (wanted is None or m.key in wanted)
    )


def markdown_reference() -> str:
    """A Markdown table of every metric: key, unit, group, meaning."""
    lines = ["| key | unit | record | better | meaning |", "|---|---|---|---|---|"]
    for m in METRICS:
        lines.append(
            f"| `{m.key}` | {m.unit or '—'} | {m.group} | {m.better or '—'} | {m.description} |"
        )
    return "\n".join(lines) + "\n"
