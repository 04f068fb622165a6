"""The end of `mrcap sweep`: per-parameter-set summary, Pareto front, figure, best parameters.

A parameter set's runs (its scenarios × seeds) are aggregated by the mean of each metric
(a rate for booleans); it is accepted when every rule holds on every run. The best parameter
set is the accepted one with the best objective (ties: the first in the space's order). The
best parameters are written as a scenario file (``best.yaml``) with the full planner section
(every `FactorGraphParams` field, so `mrcap simulate` runs exactly what the sweep measured; for
an MPC method also ``planner.mpc``, every `MPCParams` field but those matched to the factor
graph's, which the MPC policies are to read from there).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mrcap_env.metrics.spec import METRIC_BY_KEY
from mrcap_env.scenario.config import Scenario, with_overrides
from mrcap_env.scenario.files import dump_scenario
from training.common.atomic import atomic_write
from training.common.jsonio import plain
from training.experiments.sweep.space import SweepSpace, Trial
from training.experiments.sweep.space_file import MPC_MATCHED
from training.experiments.sweep.trials import base_scenario, prepare

ACCEPTED = "#14966a"
REJECTED = "#b0b4bc"
FRONT = "#1f3b73"
BEST = "#ec963c"
DPI = 150
TABLE_ROWS = 10
"""Parameter sets shown in the printed summary."""


@dataclass(frozen=True)
class ConfigSummary:
    """One parameter set over its runs.

    Attributes:
        config_id: As in the results file.
        values: Swept value of each domain, by column name.
        runs: Number of runs (scenarios × seeds) finished.
        accepted: Every acceptance rule held on every run.
        means: Mean of every numeric metric over the runs (booleans: the rate).
        objective: Mean of the objective's metric (NaN if it was never finite).
    """

    config_id: str
    values: dict[str, Any]
    runs: int
    accepted: bool
    means: dict[str, float]
    objective: float


def aggregate(
    space: SweepSpace, rows: Sequence[Mapping[str, Any]], metric_keys: Sequence[str]
) -> list[ConfigSummary]:
    """Parameter sets ranked: accepted first, then by objective, then in order of appearance."""
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(row["config_id"], []).append(row)
    out = []
    for config_id, runs in groups.items():
        means = {key: _mean([run.get(key) for run in runs]) for key in metric_keys}
        out.append(
            ConfigSummary(
                config_id=config_id,
                values={c: runs[0].get(c) for c in space.columns},
                runs=len(runs),
                accepted=space.accepted(runs),
                means=means,
                objective=means.get(space.objective.metric, math.nan),
            )
        )
    sign = 1.0 if space.objective.mode == "min" else -1.0
    order = {c.config_id: i for i, c in enumerate(out)}
    return sorted(
        out,
        key=lambda c: (
            not c.accepted,
            math.isnan(c.objective),
            sign * c.objective if not math.isnan(c.objective) else 0.0,
            order[c.config_id],
        ),
    )


def _mean(values: Sequence[Any]) -> float:
    """Mean of the finite numbers; inf if all are infinite (no obstacle); else NaN."""
    numbers = [float(v) for v in values if isinstance(v, int | float)]
    finite = [v for v in numbers if math.isfinite(v)]
    if finite:
        return float(np.mean(finite))
    return math.inf if any(math.isinf(v) for v in numbers) else math.nan


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of (n, 2) points, both coordinates minimised.

    A point is dominated if another is no worse in both and better in one. Non-finite points
    are never on the front. The indices are sorted by the first coordinate.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    finite = np.flatnonzero(np.all(np.isfinite(points), axis=1))
    order = finite[np.lexsort((points[finite, 1], points[finite, 0]))]
    front, best_y = [], math.inf
    for i in order:
        if points[i, 1] < best_y:
            front.append(i)
            best_y = points[i, 1]
    return np.array(front, dtype=int)


def best_config(configs: Sequence[ConfigSummary]) -> ConfigSummary | None:
    """The top-ranked accepted parameter set, if any."""
    return configs[0] if configs and configs[0].accepted else None


# --------------------------------------------------------------------------- text


def format_summary(
    space: SweepSpace,
    configs: Sequence[ConfigSummary],
    *,
    trials: int,
    ran: int,
    wall_s: float,
    workers: str,
) -> str:
    """The printed summary: counts, the rule, the top parameter sets, the Pareto front."""
    accepted = sum(c.accepted for c in configs)
    x, y = space.plot
    front = pareto_front(
        np.array([[c.means.get(x, math.nan), c.means.get(y, math.nan)] for c in configs])
    )
    rule = " and ".join(map(str, space.accept)) or "none (every parameter set)"
    lines = [
        f"sweep {space.name}: {space.method} in the {space.world} world, {len(configs)} "
        f"parameter set(s) x {len(space.scenarios)} scenario(s) x {len(space.seeds)} seed(s) "
        f"= {trials} trials; {ran} run now on {workers} in {wall_s:.1f} s",
        f"accept: {rule} -> {accepted}/{len(configs)} parameter sets accepted",
        f"objective: {space.objective}; Pareto front ({x} vs {y}, both minimised): "
        f"{len(front)} parameter set(s)",
    ]
    metrics = list(dict.fromkeys([space.objective.metric, x, y, *(r.metric for r in space.accept)]))
    header = ["rank", "ok", *metrics, *space.columns]
    table = [
        [
            str(i + 1),
            "yes" if c.accepted else "no",
            *(_cell(c.means.get(m)) for m in metrics),
            *(_cell(c.values.get(col)) for col in space.columns),
        ]
        for i, c in enumerate(configs[:TABLE_ROWS])
    ]
    widths = [max(len(h), *(len(r[i]) for r in table)) for i, h in enumerate(header)]
    lines.append("  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True)))
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths, strict=True)) for r in table]
    if len(configs) > TABLE_ROWS:
        lines.append(f"... {len(configs) - TABLE_ROWS} more in configs.csv")
    return "\n".join(lines)


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_cell(v) for v in value) + "]"
    return str(value)


# --------------------------------------------------------------------------- figure


def plot_tradeoff(path: str | Path, space: SweepSpace, configs: Sequence[ConfigSummary]) -> Path:
    """Scatter of the plot metrics (default time vs distance to goal) per parameter set.

    Accepted sets are green, the others grey; the box that the rules on these two metrics
    allow is shaded, the Pareto front drawn as a line and the best set starred. Times (unit s)
    are shown in ms; a y range over more than two decades is drawn on a log scale.
    """
    x_key, y_key = space.plot
    scale = {k: _axis(k)[0] for k in (x_key, y_key)}
    xs = np.array([c.means.get(x_key, math.nan) for c in configs]) * scale[x_key]
    ys = np.array([c.means.get(y_key, math.nan) for c in configs]) * scale[y_key]
    accepted = np.array([c.accepted for c in configs], dtype=bool)
    bounds = _rule_bounds(space, x_key, y_key, scale)
    fig = Figure(figsize=(7.0, 5.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for mask, color, label in ((~accepted, REJECTED, "rejected"), (accepted, ACCEPTED, "accepted")):
        ax.scatter(xs[mask], ys[mask], s=14, c=color, label=f"{label} ({int(mask.sum())})")
    front = pareto_front(np.column_stack([xs, ys]))
    if len(front):
        ax.plot(
            xs[front],
            ys[front],
            "-o",
            color=FRONT,
            ms=3,
            lw=1.2,
            drawstyle="steps-post",
            label=f"Pareto front ({len(front)})",
        )
    best = best_config(configs)
    if best is not None:
        i = list(configs).index(best)
        ax.scatter(
            [xs[i]],
            [ys[i]],
            marker="*",
            s=180,
            c=BEST,
            edgecolors="k",
            zorder=5,
            label=f"best ({space.objective})",
        )
    log_y = _limits(ax, xs, ys, bounds)
    (x0, x1), (y0, y1) = bounds
    (lx0, lx1), (ly0, ly1) = ax.get_xlim(), ax.get_ylim()
    if any(math.isfinite(v) for v in (x0, x1, y0, y1)):
        ax.fill_between(
            [max(x0, lx0), min(x1, lx1)],
            max(y0, ly0),
            min(y1, ly1),
            color=ACCEPTED,
            alpha=0.1,
            lw=0,
            label="accepted region",
        )
        for value in (x0, x1):
            if math.isfinite(value):
                ax.axvline(value, color=ACCEPTED, lw=0.8, ls="--")
        for value in (y0, y1):
            if math.isfinite(value):
                ax.axhline(value, color=ACCEPTED, lw=0.8, ls="--")
    ax.set_xlabel(_axis(x_key)[1])
    ax.set_ylabel(_axis(y_key)[1] + (" (log)" if log_y else ""))
    ax.set_title(f"{space.name}: {len(configs)} parameter sets ({space.method}, {space.world})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=DPI, bbox_inches="tight", pad_inches=0.1)
    return Path(path)


def _rule_bounds(
    space: SweepSpace, x_key: str, y_key: str, scale: Mapping[str, float]
) -> list[list[float]]:
    """[[x_low, x_high], [y_low, y_high]] that the rules on the plotted metrics allow."""
    bounds = {x_key: [-math.inf, math.inf], y_key: [-math.inf, math.inf]}
    for rule in space.accept:
        if rule.metric not in bounds:
            continue
        value = rule.threshold * scale[rule.metric]
        if rule.op in ("<", "<="):
            bounds[rule.metric][1] = min(bounds[rule.metric][1], value)
        elif rule.op in (">", ">="):
            bounds[rule.metric][0] = max(bounds[rule.metric][0], value)
    return [bounds[x_key], bounds[y_key]]


def _limits(ax: Any, xs: np.ndarray, ys: np.ndarray, bounds: list[list[float]]) -> bool:
    """Axis limits that hold the data and the finite rule thresholds; whether y is log."""
    limits = []
    for values, (low, high) in zip((xs, ys), bounds, strict=True):
        finite = [*values[np.isfinite(values)], *(v for v in (low, high) if math.isfinite(v))]
        limits.append((min(finite, default=0.0), max(finite, default=1.0)))
    (x_min, x_max), (y_min, y_max) = limits
    positive = ys[np.isfinite(ys) & (ys > 0)]
    log_y = len(positive) == np.isfinite(ys).sum() > 0 and y_max / positive.min() > 100
    pad = 0.05 * (x_max - x_min or 1.0)
    ax.set_xlim(min(0.0, x_min) if x_min >= 0 else x_min - pad, x_max + pad)
    if log_y:
        ax.set_yscale("log")
        ax.set_ylim(positive.min() / 3, y_max * 3)
    else:
        pad = 0.05 * (y_max - y_min or 1.0)
        ax.set_ylim(min(0.0, y_min) if y_min >= 0 else y_min - pad, y_max + pad)
    return bool(log_y)


def _axis(key: str) -> tuple[float, str]:
    """Scale and label of a plotted metric: its unit from `METRICS`, seconds shown as ms."""
    if key not in METRIC_BY_KEY:
        return 1.0, key.replace("_", " ")
    spec = METRIC_BY_KEY[key]
    if spec.unit == "s":
        return 1e3, f"{spec.name} [ms]"
    return 1.0, spec.label


# --------------------------------------------------------------------------- best file


def best_scenario(
    space: SweepSpace, best: ConfigSummary, overrides: Mapping[str, Any], entry: str
) -> Scenario:
    """Scenario ``entry`` with the best parameters, as `mrcap simulate` should run it.

    Its ``planner`` holds every `FactorGraphParams` field, so no default of the reader can
    differ from what the sweep ran; for an MPC method also an ``mpc`` mapping of every
    `MPCParams` field except those matched to the factor graph's (N, Ts, radii).

    Args:
        space: The sweep.
        best: The best parameter set.
        overrides: Its group → field → value overrides (as in the results file).
        entry: The scenario entry to write.
    """
    trial = Trial("", best.config_id, best.values, dict(overrides), entry, 0)
    setup = prepare(space, trial, base_scenario(space, entry))
    planner = plain(dataclasses.asdict(setup.fg))
    if setup.mpc is not None:
        mpc = dataclasses.asdict(setup.mpc)
        planner["mpc"] = plain({k: v for k, v in mpc.items() if k not in MPC_MATCHED})
    return with_overrides(setup.scenario, planner=planner)


def write_best(
    path: str | Path,
    space: SweepSpace,
    best: ConfigSummary,
    overrides: Mapping[str, Any],
    entry: str,
) -> Path:
    """Write the best parameters as a scenario file (`dump_scenario`), atomically."""
    scenario = best_scenario(space, best, overrides, entry)
    rules = " and ".join(map(str, space.accept)) or "none"
    policy = "fg" if space.method == "fg" else space.method.removesuffix(":g")
    header = [
        f"# Best parameters of sweep {space.name!r} ({space.method}, {space.world} world) from "
        f"{best.runs} run(s) on {', '.join(space.scenarios)};",
        f"# accepted: {rules}; objective {space.objective} = {best.objective:.6g}.",
        f"# Swept: {', '.join(f'{k} = {_cell(v)}' for k, v in best.values.items()) or '-'}.",
        f"# Run it: mrcap simulate {Path(path).name} --world {space.world} --policy {policy}",
    ]
    if policy != "fg":
        header.append("# planner.mpc: the MPC's own parameters (MPCParams fields).")
    with atomic_write(path, "w") as f:
        f.write("\n".join(header) + "\n" + dump_scenario(scenario))
    return Path(path)


__all__ = [
    "ConfigSummary",
    "aggregate",
    "best_config",
    "best_scenario",
    "format_summary",
    "pareto_front",
    "plot_tradeoff",
    "write_best",
]
