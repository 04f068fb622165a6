"""Episode figures (matplotlib) and animations (imageio), each written atomically.

Figures are built with matplotlib's object API on an Agg canvas, never through pyplot, so this
module selects no global backend and leaves no open figures behind.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from training.common.atomic import atomic_path, atomic_write

PLOT_WIDTH = 7.0
"""Largest width of the top-view axes [in]; the axes keep the scene's aspect at 1:1."""
PLOT_HEIGHT = 7.0
"""Largest height of the top-view axes [in]."""
SIDE_WIDTH = 2.6
"""Room for the legend right of the axes [in] (the saved figure is cropped to its content)."""
LINE_HEIGHT = 0.2
"""Height of one legend or metrics line [in]."""
MARGIN = 0.5
"""World margin around the data [m]."""
DPI = 150

CENTROID = "#1f3b73"
PLANNED = "#2f7fe0"
REFERENCE = "#8a8a8a"
OBSTACLE = "#4a4c54"
SAFETY = "#ec963c"
START = "#5c6677"
GOAL = "#14966a"


def plot_trajectory(
    path: str | os.PathLike,
    *,
    obstacles: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    centroid_xy: np.ndarray,
    robot_xy: np.ndarray | None = None,
    planned_paths: Sequence[np.ndarray] | None = None,
    safety_radius: float | None = None,
    title: str = "",
    metrics: Mapping[str, Any] | None = None,
) -> Path:
    """Write a top-view PNG of one episode.

    Args:
        path: Output PNG file.
        obstacles: (M, 3) obstacle x, y, radius [m].
        start: Payload start pose (x, y[, heading]) [m, rad].
        goal: Payload goal pose (x, y[, heading]) [m, rad].
        centroid_xy: (T, 2) payload centroid path [m].
        robot_xy: (T, I, 2) robot centre paths [m]; NaN rows (detached robots) leave gaps.
        planned_paths: Planned centroid paths, each (P, 2) [m].
        safety_radius: Clearance kept from each obstacle edge [m], drawn as a ring of radius
            obstacle radius + `safety_radius`.
        title: Figure title.
        metrics: Named episode metrics for the text box, in the given order.

    Returns:
        The written path.
    """
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    start_xy, goal_xy = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
    centroid_xy = np.asarray(centroid_xy, dtype=float).reshape(-1, 2)
    plans = [np.asarray(p, dtype=float).reshape(-1, 2) for p in planned_paths or ()]
    ring = 0.0 if safety_radius is None else float(safety_radius)
    lines = _format_metrics(metrics or {})

    lo, hi = _bounds(obstacles, ring, start_xy, goal_xy, centroid_xy, robot_xy, plans)
    fig, ax = _figure(hi - lo)
    _draw_scene(ax, obstacles, safety_radius, start_xy, goal_xy, centroid_xy, robot_xy, plans)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.set_axisbelow(True)
    if title:
        ax.set_title(title)
    _draw_legend_and_metrics(ax, lines)
    with atomic_write(path) as f:
        # The tight box takes in the legend and metrics box outside the axes.
        fig.savefig(f, format="png", dpi=DPI, bbox_inches="tight", pad_inches=0.1)
    return Path(path)


def write_animation(path: str | os.PathLike, frames: Sequence[np.ndarray], fps: int = 10) -> Path:
    """Write frames as a looping GIF, or as an MP4 if `path` ends in `.mp4`.

    Pillow merges consecutive identical frames of a GIF into one longer frame. MP4 needs the
    optional `imageio-ffmpeg` package.

    Args:
        path: Output file ending in `.gif` or `.mp4`.
        frames: Equal-sized (H, W, 3) uint8 RGB frames.
        fps: Frames per second.

    Returns:
        The written path.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"write_animation path={str(path)!r}: the suffix must be .gif or .mp4")
    if not fps > 0:
        raise ValueError(f"write_animation fps={fps!r}: must be > 0")
    stack = _stack_frames(frames)
    if suffix == ".gif":
        with atomic_path(path) as temp:
            iio.imwrite(
                temp,
                stack,
                plugin="pillow",
                extension=".gif",
                mode="RGB",
                is_batch=True,
                duration=1000.0 / fps,
                loop=0,
            )
        return path
    try:
        import imageio_ffmpeg  # noqa: F401 (only checks that the encoder is installed)
    except ImportError as err:
        raise ImportError(
            f"writing {path.name} needs imageio-ffmpeg (pip install imageio-ffmpeg); "
            "or write a .gif instead"
        ) from err
    with atomic_path(path) as temp:
        # yuv420p needs even sizes; a block of 2 stretches odd ones by one pixel, not up to 15.
        iio.imwrite(
            temp,
            stack,
            plugin="FFMPEG",
            extension=".mp4",
            is_batch=True,
            fps=fps,
            codec="libx264",
            macro_block_size=2,
        )
    return path


def _stack_frames(frames: Sequence[np.ndarray]) -> np.ndarray:
    """Check frames are equal-sized (H, W, 3) uint8 and stack them to (N, H, W, 3)."""
    if len(frames) == 0:
        raise ValueError("write_animation frames: need at least one frame")
    first = np.asarray(frames[0])
    for i, frame in enumerate(frames):
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(
                f"write_animation frames[{i}]: need (H, W, 3) uint8, got "
                f"{frame.shape} {frame.dtype}"
            )
        if frame.shape != first.shape:
            raise ValueError(
                f"write_animation frames[{i}]: shape {frame.shape} differs from "
                f"frames[0] {first.shape}"
            )
    return np.stack([np.asarray(f) for f in frames])


def _bounds(
    obstacles: np.ndarray,
    ring: float,
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    centroid_xy: np.ndarray,
    robot_xy: np.ndarray | None,
    plans: list[np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Lower-left and upper-right corners [m] of everything drawn, plus `MARGIN`."""
    points = [start_xy[None], goal_xy[None], centroid_xy, *plans]
    if robot_xy is not None:
        points.append(np.asarray(robot_xy, dtype=float).reshape(-1, 2))
    reach = obstacles[:, 2:] + ring
    points += [obstacles[:, :2] - reach, obstacles[:, :2] + reach]
    xy = np.concatenate(points)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    return xy.min(axis=0) - MARGIN, xy.max(axis=0) + MARGIN


def _figure(extent: np.ndarray) -> tuple[Figure, Axes]:
    """A figure on an Agg canvas holding axes sized to the world extent (2,) [m] at 1:1."""
    inch_per_m = min(PLOT_WIDTH / extent[0], PLOT_HEIGHT / extent[1])
    w, h = extent * inch_per_m
    left, bottom, top = 0.7, 0.55, 0.4
    fig = Figure(figsize=(left + w + SIDE_WIDTH, bottom + h + top))
    FigureCanvasAgg(fig)
    fw, fh = fig.get_size_inches()
    ax = fig.add_axes((left / fw, bottom / fh, w / fw, h / fh))
    return fig, ax


def _draw_scene(
    ax: Axes,
    obstacles: np.ndarray,
    safety_radius: float | None,
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    centroid_xy: np.ndarray,
    robot_xy: np.ndarray | None,
    plans: list[np.ndarray],
) -> None:
    for k, (x, y, r) in enumerate(obstacles):
        ax.add_patch(Circle((x, y), r, color=OBSTACLE, label="obstacle" if k == 0 else None))
        if safety_radius is not None:
            ax.add_patch(
                Circle(
                    (x, y),
                    r + safety_radius,
                    fill=False,
                    color=SAFETY,
                    lw=0.9,
                    ls="--",
                    label="safety radius" if k == 0 else None,
                )
            )
    ax.plot(
        *np.stack([start_xy, goal_xy]).T, color=REFERENCE, lw=1.0, ls="--", label="straight line"
    )
    if robot_xy is not None:
        robots = np.asarray(robot_xy, dtype=float)
        for i in range(robots.shape[1]):
            ax.plot(
                robots[:, i, 0],
                robots[:, i, 1],
                lw=0.7,
                alpha=0.75,
                color=f"C{i % 10}",
                label="robots" if i == 0 else None,
            )
    for k, plan in enumerate(plans):
        ax.plot(
            plan[:, 0],
            plan[:, 1],
            color=PLANNED,
            lw=0.8,
            alpha=0.45,
            marker=".",
            ms=2.5,
            label="planned" if k == 0 else None,
        )
    ax.plot(centroid_xy[:, 0], centroid_xy[:, 1], color=CENTROID, lw=2.0, label="centroid")
    if len(centroid_xy):
        ax.plot(*centroid_xy[-1], "o", color=CENTROID, ms=4)
    ax.plot(*start_xy, "o", color=START, ms=7, mfc="white", mew=1.6, label="start")
    ax.plot(*goal_xy, "X", color=GOAL, ms=9, label="goal")


def _draw_legend_and_metrics(ax: Axes, lines: list[str]) -> None:
    """Legend right of the axes; the metrics box under it, or beside it if the axes are flat."""
    handles, labels = ax.get_legend_handles_labels()
    # Patch handles show as filled squares; a marker and a dashed line read better.
    handles = [
        Line2D([], [], marker="o", ls="", color=OBSTACLE, ms=6)
        if label == "obstacle"
        else Line2D([], [], ls="--", color=SAFETY)
        if label == "safety radius"
        else h
        for h, label in zip(handles, labels, strict=True)
    ]
    legend = ax.legend(
        handles,
        labels,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        frameon=False,
        fontsize=8,
        borderaxespad=0.0,
    )
    if not lines:
        return
    height = ax.get_position().height * ax.figure.get_size_inches()[1]
    beside = height < (len(labels) + len(lines) + 2) * LINE_HEIGHT
    corner, offset = ((1.0, 1.0), (12.0, 0.0)) if beside else ((0.0, 0.0), (4.0, -10.0))
    # Anchored to a corner of the legend, so it follows the legend's size.
    ax.annotate(
        "\n".join(lines),
        xy=corner,
        xycoords=legend,
        xytext=offset,
        textcoords="offset points",
        va="top",
        ha="left",
        family="monospace",
        fontsize=7.5,
        bbox={"boxstyle": "round,pad=0.5", "fc": "white", "ec": "0.75"},
    )


def _format_metrics(metrics: Mapping[str, Any]) -> list[str]:
    """One `name  value` line per metric, names padded to a column."""
    if not metrics:
        return []
    width = max(len(str(k)) for k in metrics)
    return [f"{str(k):<{width}}  {_format_value(v)}" for k, v in metrics.items()]


def _format_value(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, Integral):
        return str(int(value))
    if isinstance(value, Real):
        return f"{float(value):.4g}"
    return str(value)
