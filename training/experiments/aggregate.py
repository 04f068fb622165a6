"""Scores over several training seeds: interquartile means with stratified-bootstrap intervals.

A learner trained with R seeds and tested on L layouts gives an (R, L) matrix of episode scores
(1/0 for success). Its score is the interquartile mean (IQM) over the runs of each run's mean
over the layouts: the mean of the middle 50 % of runs, robust to one lucky or unlucky seed and
less noisy than the median (Agarwal et al., "Deep RL at the edge of the statistical precipice",
NeurIPS 2021). The 95 % interval is a percentile bootstrap that resamples, in each replicate,
the runs with replacement and, independently, the layouts (the same layouts for every run, as
they were played): both the training seed and the choice of test layouts are sources of
variance. With one run (the expert) only the layouts are resampled.

A group of runs is named by a policy spec with a glob in its folder (`ppo-vec:runs/ppo-s*`):
`expand_groups` lists its members.
"""

from __future__ import annotations

import glob
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from training.common.atomic import atomic_write

GLOB_CHARS = "*?["


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean along `axis`: the mean of the values between the 25th and 75th
    percentiles, the quartiles' values counted by the fraction of them inside (as
    `scipy.stats.trim_mean(values, 0.25)` for sizes divisible by 4, smooth for others)."""
    values = np.sort(np.asarray(values, dtype=float), axis=axis)
    n = values.shape[axis]
    edges = np.arange(n + 1) / n  # value k covers the quantile range [k/n, (k+1)/n]
    weights = np.clip(np.minimum(edges[1:], 0.75) - np.maximum(edges[:-1], 0.25), 0.0, None)
    shape = [1] * values.ndim
    shape[axis] = n
    return (values * weights.reshape(shape)).sum(axis=axis) / 0.5


def iqm_interval(
    scores: np.ndarray, rng: np.random.Generator, resamples: int = 2000
) -> tuple[float, float, float]:
    """IQM over runs of each run's mean over layouts, and its 95 % stratified-bootstrap interval.

    Args:
        scores: (R, L) scores of R runs on the same L layouts.
        rng: The bootstrap's generator.
        resamples: Bootstrap replicates.

    Returns:
        (estimate, low, high).
    """
    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 2 or not scores.size:
        raise ValueError(f"scores must be a non-empty (runs, layouts) matrix, got {scores.shape}")
    runs, layouts = scores.shape
    estimate = float(iqm(scores.mean(axis=1)))
    stats = np.empty(resamples)
    for k in range(resamples):  # one (R, L) fancy index per replicate: small R and L
        rows = rng.integers(0, runs, runs) if runs > 1 else np.zeros(1, dtype=int)
        cols = rng.integers(0, layouts, layouts)
        stats[k] = iqm(scores[np.ix_(rows, cols)].mean(axis=1))
    low, high = np.percentile(stats, [2.5, 97.5])
    return estimate, float(low), float(high)


def expand_groups(specs: Sequence[str]) -> dict[str, list[str]]:
    """Policy spec -> its member specs: a spec whose folder has a glob lists the run folders it
    matches (sorted), any other spec is a group of itself.

    Raises:
        ValueError: a glob that matches no folder.
    """
    groups: dict[str, list[str]] = {}
    for spec in specs:
        kind, sep, folder = spec.partition(":")
        if not sep or not any(c in folder for c in GLOB_CHARS):
            groups[spec] = [spec]
            continue
        matches = sorted(p for p in glob.glob(folder) if Path(p).is_dir())
        if not matches:
            raise ValueError(f"{spec}: the pattern {folder!r} matches no run folder")
        groups[spec] = [f"{kind}:{m}" for m in matches]
    return groups


def _episode_scores(records: list[dict[str, Any]], key: str) -> np.ndarray:
    """Per-episode scores: `success`, `contact_free` (success without any contact), or a metric
    over the episodes that reached the goal (NaN for the others)."""
    if key == "success":
        return np.array([float(r["success"]) for r in records])
    if key == "contact_free":
        return np.array([float(r["success"] and r["collisions"] == 0) for r in records])
    values = [r[key] if r["success"] and r[key] is not None else math.nan for r in records]
    return np.array(values, dtype=float)


def aggregate(
    records: dict[str, list[dict[str, Any]]],
    groups: dict[str, list[str]],
    *,
    resamples: int = 2000,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """One row per group: its runs, success and contact-free success as IQM and interval.

    Success rates are IQMs over runs with intervals (`iqm_interval`); time and force are
    means over the reached episodes of all runs, with the per-run spread (min, max).
    """
    rng = np.random.default_rng(seed)
    rows = []
    for name, members in groups.items():
        runs = [records[m] for m in members]
        row: dict[str, Any] = {"group": name, "runs": len(runs), "members": members,
                               "episodes": len(runs[0])}  # fmt: skip
        for field in ("success", "contact_free"):
            matrix = np.stack([_episode_scores(r, field) for r in runs])
            estimate, low, high = iqm_interval(matrix, rng, resamples)
            row[f"{field}_iqm"], row[f"{field}_ci95"] = estimate, [low, high]
            row[f"{field}_per_run"] = matrix.mean(axis=1).tolist()
        for field in ("time_to_goal_s", "peak_joint_force_n"):
            per_run = [np.nanmean(v) if np.isfinite(v).any() else math.nan
                       for v in (_episode_scores(r, field) for r in runs)]  # fmt: skip
            finite = [v for v in per_run if math.isfinite(v)]
            row[field] = float(np.mean(finite)) if finite else math.nan
            row[f"{field}_range"] = [min(finite), max(finite)] if finite else [math.nan] * 2
        rows.append(row)
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The aggregate rows as a Markdown table (rendered into the docs from the JSON too)."""

    def pct(row: dict[str, Any], field: str) -> str:
        low, high = row[f"{field}_ci95"]
        return f"{row[f'{field}_iqm']:.0%} [{low:.0%}, {high:.0%}]"

    def spread(row: dict[str, Any], field: str, fmt: str) -> str:
        value, (low, high) = row[field], row[f"{field}_range"]
        if not math.isfinite(value):
            return "–"
        if row["runs"] == 1:
            return fmt.format(value)
        return f"{fmt.format(value)} ({fmt.format(low)}–{fmt.format(high)})"

    lines = [
        "| policy | runs | success, IQM [95 % CI] | contact-free success, IQM [95 % CI] "
        "| time to goal [s] | peak joint force [N] |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['group']}` | {r['runs']} | {pct(r, 'success')} | {pct(r, 'contact_free')} "
            f"| {spread(r, 'time_to_goal_s', '{:.1f}')} "
            f"| {spread(r, 'peak_joint_force_n', '{:.1f}')} |"
        )
    return "\n".join(lines) + "\n"


def learning_curves(path: Path, groups: dict[str, list[str]]) -> bool:
    """Plot each learned group's periodic evaluations (success rate and distance to goal
    against env steps and wall time: the runs' mean and their range) from the members'
    `evaluations.json`; False (and no file) when no member has evaluations."""
    from training.learning.runs import RunFolder

    curves = {}
    for name, members in groups.items():
        runs = []
        for spec in members:
            _, sep, folder = spec.partition(":")
            records = RunFolder(Path(folder)).read_evaluations() if sep else []
            records = [r for r in records if "success_rate" in r]
            if records:
                runs.append(records)
        if runs:
            curves[name] = runs
    if not curves:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), layout="constrained")
    for name, runs in curves.items():
        n = min(len(r) for r in runs)
        for col, xkey in enumerate(("timesteps", "wall_time_s")):
            x = np.mean([[r.get(xkey, r.get("step", i)) for i, r in enumerate(run[:n])]
                         for run in runs], axis=0)  # fmt: skip
            for row, ykey in enumerate(("success_rate", "distance_to_goal_m")):
                y = np.array([[r[ykey] for r in run[:n]] for run in runs], dtype=float)
                ax = axes[row, col]
                (line,) = ax.plot(x, y.mean(axis=0), label=f"{name} ({len(runs)} runs)")
                ax.fill_between(x, y.min(axis=0), y.max(axis=0), alpha=0.2,
                                color=line.get_color())  # fmt: skip
                ax.set(xlabel="env steps" if col == 0 else "wall time [s]", ylabel=ykey)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("periodic evaluations on the validation seeds (mean and range over runs)")
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)
    return True
