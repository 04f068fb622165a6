"""Figures of `mrcap bench` (matplotlib, no pyplot), each written atomically as a PNG."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from mrcap_env.metrics.episode import SYSTEM_RADIUS_M
from training.common.atomic import atomic_write
from training.experiments.paper.core import METHODS, method_key

DPI = 120


def colour(method: str) -> str | None:
    """A method's colour (`core.METHODS`, from the planner factory), read under any spelling
    `mrcap bench` wrote (results written before the keys were `mpc-c:g`); None if unknown."""
    method = method_key(method)
    return METHODS[method].colour if method in METHODS else None


def _save(fig: Figure, path: str | os.PathLike) -> None:
    FigureCanvasAgg(fig)
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=DPI, bbox_inches="tight", pad_inches=0.1)


def _obstacles(ax: Axes, obstacles: Sequence[Sequence[float]], ring: float) -> None:
    for o in obstacles:
        ax.add_patch(Circle(o[:2], ring, fill=False, linestyle=":", color="0.5", linewidth=0.8))
        ax.plot(o[0], o[1], "x", color="0.2", markersize=6)


def table1_figure(
    path: str | os.PathLike,
    rows: Sequence[Mapping[str, Any]],
    obstacles: Sequence[Sequence[float]],
    start: Sequence[float],
    goal: Sequence[float],
) -> None:
    """Exp 1 centroid paths of every method, with the 0.5 m check ring around each obstacle."""
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax = fig.add_subplot()
    _obstacles(ax, obstacles, SYSTEM_RADIUS_M)
    ax.plot([start[0], goal[0]], [start[1], goal[1]], color="0.75", linewidth=1, label="reference")
    for r in rows:
        xy = np.asarray(r["centroid_xy"])
        free = "free" if r["obstacle_free"] else "collides"
        ax.plot(
            xy[:, 0],
            xy[:, 1],
            "o-",
            markersize=2.5,
            linewidth=1.2,
            color=colour(r["method"]),
            label=f"{r['label']}: {r['time_ms']:.1f} ms, dev {r['avg_deviation_m']:.3f} m, {free}",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.set_title("Exp 1, pure kinematic simulation (dotted: 0.5 m collision check)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2, fontsize=8, frameon=False)
    _save(fig, path)


def fig4_figure(
    path: str | os.PathLike,
    sweeps: Mapping[str, Sequence[Mapping[str, Any]]],
    methods: Sequence[str],
    labels: Mapping[str, str],
) -> None:
    """Two panels like the paper's Fig. 4: time against robots, time against obstacles."""
    fig = Figure(figsize=(10, 4), layout="constrained")
    for index, (axis, xlabel) in enumerate((("robots", "robots"), ("obstacles", "obstacles"))):
        ax = fig.add_subplot(1, 2, index + 1)
        for key in methods:
            rows = [r for r in sweeps[axis] if r["method"] == key]
            if not rows:
                continue
            x = [r[axis] for r in rows]
            ax.plot(x, [r["time_ms"] for r in rows], "o-", color=colour(key), label=labels[key])
        if axis == "robots" and sweeps[axis]:
            ax.set_xscale("log", base=2)
            values = sorted({r[axis] for r in sweeps[axis]})
            ax.set_xticks(values, [str(v) for v in values])
        ax.set_xlabel(xlabel)
        ax.set_ylabel("optimisation time per run [ms]")
        ax.set_ylim(bottom=0)
        ax.grid(True, color="0.9", linewidth=0.6)
        ax.legend(fontsize=8)
        ax.set_title(f"time against {xlabel}")
    _save(fig, path)


def table3_figure(
    path: str | os.PathLike, rows: Sequence[Mapping[str, Any]], scenario: Any
) -> None:
    """Centroid paths and the inter-robot error over time, one line per method."""
    fig = Figure(figsize=(10, 4), layout="constrained")
    paths, errors = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    start, goal = np.asarray(scenario.start)[:2], np.asarray(scenario.goal)[:2]
    paths.plot(*np.column_stack([start, goal]), color="0.75", linewidth=1, label="reference")
    for r in rows:
        xy = np.asarray(r["centroid_xy"])
        color = colour(r["method"])
        paths.plot(xy[:, 0], xy[:, 1], color=color, linewidth=1.2, label=r["label"])
        errors.plot(
            r["times_s"],
            1e3 * np.asarray(r["inter_robot_error_m"], dtype=float),
            color=color,
            linewidth=1.0,
            label=r["label"],
        )
    paths.set_aspect("equal", adjustable="datalim")
    paths.set_xlabel("x [m]")
    paths.set_ylabel("y [m]")
    paths.set_title(f"{scenario.name}: centroid paths")
    errors.set_xlabel("time [s]")
    errors.set_ylabel("inter-robot error [mm]")
    errors.set_title("max |d_ij(t) - d_ij(0)| over pairs")
    for ax in (paths, errors):
        ax.grid(True, color="0.9", linewidth=0.6)
        ax.legend(fontsize=8)
    _save(fig, path)


def hardware_figure(
    path: str | os.PathLike,
    trials: Mapping[str, Sequence[Mapping[str, Any]]],
    scenarios: Mapping[str, Any],
) -> None:
    """Like the paper's Fig. 5: per trial, the paths (top) and the inter-robot error (bottom)."""
    fig = Figure(figsize=(4 * len(trials), 7), layout="constrained")
    for column, (name, rows) in enumerate(trials.items()):
        paths = fig.add_subplot(2, len(trials), column + 1)
        errors = fig.add_subplot(2, len(trials), len(trials) + column + 1)
        scenario = scenarios[name]
        for x, y, radius in getattr(scenario, "obstacles", ()):
            paths.add_patch(Circle((x, y), radius, color="0.3"))
        for r in rows:
            xy = np.asarray(r["centroid_xy"])
            color = colour(r["method"])
            paths.plot(xy[:, 0], xy[:, 1], color=color, linewidth=1.2, label=r["label"])
            errors.plot(
                r["times_s"],
                1e3 * np.asarray(r["inter_robot_error_m"], dtype=float),
                color=color,
                linewidth=1.0,
                label=r["label"],
            )
        goal = np.asarray(scenario.goal)[:2]
        paths.plot(*goal, "*", color="#14966a", markersize=10)
        paths.set_aspect("equal", adjustable="datalim")
        paths.set_title(name)
        paths.set_xlabel("x [m]")
        paths.set_ylabel("y [m]")
        errors.set_xlabel("time [s]")
        errors.set_ylabel("inter-robot error [mm]")
        for ax in (paths, errors):
            ax.grid(True, color="0.9", linewidth=0.6)
            ax.legend(fontsize=7)
    _save(fig, path)
