"""`mrcap bench table1` and `mrcap bench fig4`: the paper's pure kinematic simulation (Exp 1).

Times are the paper's "optimisation time": the wall time of the whole k-loop (plan, robot
commands, motion, as the authors' timer measures it; docs/design-notes.md, "Metrics"), and,
as ``solve_ms``, the planner calls alone.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mrcap_env.scenario.presets import EXP1_PAPER_GOAL, EXP1_PAPER_START
from training.experiments.paper import figures as bench_figures
from training.experiments.paper.core import (
    FG_KEYS,
    METHODS,
    Run,
    check_counts,
    fmt_num,
    fmt_statuses,
    fmt_yes,
    interleave,
    kinematic_run,
    paired_ratio,
    parse_ints,
    selected,
    setting,
    summarize,
    write_outputs,
)
from training.experiments.paper.published import (
    OBSTACLE_SETS,
    PAPER_FIG4,
    PAPER_FIG4_COUNTS,
    PAPER_TABLE1,
)

TABLE1_METHODS = tuple(METHODS)
FIG4_METHODS = ("fg", "fg-fast", "mpc-c:g", "mpc-p:g", "hqp")
TABLE1_CSV_KEYS = (
    "time_ms",
    "ratio_to_fg",
    "solve_ms",
    "avg_deviation_m",
    "distance_to_goal_m",
    "path_length_m",
    "obstacle_free",
    "min_clearance_m",
    "solver_iterations",
    "formation_rotations",
)
"""Columns of table1.csv after the method (then the paper's values): the run's metrics
(`mrcap_env.metrics.spec.METRICS`) and ``ratio_to_fg``, the median ratio of times to FG's."""
FIG4_CSV_KEYS = (
    "time_ms",
    "ratio_to_fg",
    "fg_time_saving_pct",
    "fg_fast_time_saving_pct",
    "solve_ms",
    "avg_deviation_m",
    "distance_to_goal_m",
    "path_length_m",
    "obstacle_free",
    "min_clearance_m",
    "solver_iterations",
)
"""Columns of fig4.csv after the sweep point and method; ``fg_time_saving_pct`` is
100 (1 - median t_FG / t_method), ``fg_fast_time_saving_pct`` the same for FG banded."""

# --------------------------------------------------------------------------- table1


def table1(args: argparse.Namespace) -> dict[str, Any]:
    """Table I: Exp 1 in the pure simulation for every method, beside the paper's Table I."""
    check_counts(args)
    methods = selected(args.methods, TABLE1_METHODS)
    obstacles = OBSTACLE_SETS[5]
    cases = {
        key: (lambda m=METHODS[key]: kinematic_run(m, obstacles, args.robots)) for key in methods
    }
    runs = interleave(cases, args.repeats, args.warmup, args.seed, args.quiet, "table1")
    rows = []
    for key in methods:
        row = {"method": key, "label": METHODS[key].label, **summarize(runs[key])}
        if "fg" in runs:
            row["ratio_to_fg"] = paired_ratio(runs[key], runs["fg"])
        row["paper"] = PAPER_TABLE1.get(key.removesuffix("-r0.5"), {})
        rows.append(row)
    result = {
        "command": "table1",
        "setting": setting(args, robots=args.robots, obstacles=5),
        "rows": rows,
    }
    print(format_table1(result))
    write_outputs(args.out, "table1", result, _table1_csv(rows))
    draw_table1(args.out, result)
    return result


def draw_table1(out: str | Path, result: dict[str, Any]) -> None:
    """TABLE1.png from a `table1` result (also read back from its JSON)."""
    bench_figures.table1_figure(Path(out) / "table1.png", result["rows"], OBSTACLE_SETS[5],
                                EXP1_PAPER_START, EXP1_PAPER_GOAL)  # fmt: skip


def format_table1(result: dict[str, Any]) -> str:
    s = result["setting"]
    lines = [
        f"Table I: Exp 1, pure kinematic simulation, {s['robots']} robots, "
        f"median of {s['repeats']} interleaved repeats (x FG: median of per-repeat ratios)",
        f"{'method':<16}{'time ms':>9}{'paper':>8}{'x FG':>7}{'cpu':>8}{'solve':>8} |"
        f"{'dev m':>8}{'paper':>6} |"
        f"{'goal m':>9}{'paper':>7} |{'length m':>9}{'paper':>6} |{'free':>5}{'paper':>6}"
        f" |{'clear m':>8}{'evals':>7}  statuses",
    ]
    for r in result["rows"]:
        p = r["paper"]
        lines.append(
            f"{r['label']:<16}{r['time_ms']:>9.2f}{fmt_num(p.get('time_ms'), '.2f'):>8}"
            f"{fmt_num(r.get('ratio_to_fg'), '.2f'):>7}{fmt_num(r.get('cpu_ms'), '.2f'):>8}"
            f"{r['solve_ms']:>8.2f} |"
            f"{r['avg_deviation_m']:>8.4f}"
            f"{fmt_num(p.get('avg_deviation_m'), '.2f'):>6} |{r['distance_to_goal_m']:>9.1e}"
            f"{fmt_num(p.get('distance_to_goal_m'), '.3f'):>7} |{r['path_length_m']:>9.3f}"
            f"{fmt_num(p.get('path_length_m'), '.2f'):>6} |{fmt_yes(r['obstacle_free']):>5}"
            f"{fmt_yes(p.get('obstacle_free')):>6} |{fmt_num(r['min_clearance_m'], '.3f'):>8}"
            f"{r['solver_iterations']:>7}  {fmt_statuses(r['statuses'])}"
        )
    lines.append(
        "time: the whole k-loop (plan, robot commands, motion), the paper's measure; "
        "cpu: its process time; solve: the planner calls alone (ms)"
    )
    lines.append(
        "evals: LM iterations (FG) or objective evaluations (MPC), summed over the run;"
        " clear: smallest centroid-obstacle distance (the check is at 0.5 m)"
    )
    return "\n".join(lines)


def _table1_csv(rows: list[Run]) -> list[dict[str, Any]]:
    keys = TABLE1_CSV_KEYS
    out = []
    for r in rows:
        line = {"method": r["method"], **{k: r.get(k) for k in keys}}
        line.update({f"paper_{k}": v for k, v in r["paper"].items()})
        out.append(line)
    return out


# --------------------------------------------------------------------------- fig4


def fig4(args: argparse.Namespace) -> dict[str, Any]:
    """Fig. 4: time, deviation and path length against robots (Exp 1) and obstacle sets."""
    check_counts(args)
    methods = selected(args.methods, FIG4_METHODS)
    robots, counts = parse_ints(args.robots, "--robots"), parse_ints(args.obstacles, "--obstacles")
    unknown = sorted(set(counts) - set(OBSTACLE_SETS))
    if unknown:
        raise ValueError(f"--obstacles {unknown}: known sets are {sorted(OBSTACLE_SETS)}")
    cases: dict[str, Callable[[], Run]] = {}
    for n in robots:
        for key in methods:
            cases[f"robots/{n}/{key}"] = lambda m=METHODS[key], n=n: kinematic_run(
                m, OBSTACLE_SETS[5], n
            )
    for count in counts:
        for key in methods:
            cases[f"obstacles/{count}/{key}"] = lambda m=METHODS[key], c=count: kinematic_run(
                m, OBSTACLE_SETS[c], args.base_robots
            )
    runs = interleave(cases, args.repeats, args.warmup, args.seed, args.quiet, "fig4")
    sweeps = {
        "robots": _sweep(runs, "robots", robots, methods),
        "obstacles": _sweep(runs, "obstacles", counts, methods),
    }
    result = {
        "command": "fig4",
        "setting": setting(
            args,
            robots=robots,
            obstacle_counts=counts,
            base_robots=args.base_robots,
            robot_sweep_obstacles=5,
        ),
        "obstacle_sets": {str(c): [list(o) for o in OBSTACLE_SETS[c]] for c in counts},
        "sweeps": sweeps,
        "summary": _fig4_summary(runs, sweeps, robots, counts, methods),
        "paper": {"counts": PAPER_FIG4_COUNTS, **PAPER_FIG4},
    }
    print(format_fig4(result))
    write_outputs(args.out, "fig4", result, _fig4_csv(sweeps))
    draw_fig4(args.out, result)
    return result


def draw_fig4(out: str | Path, result: dict[str, Any]) -> None:
    """FIG4.png from a `fig4` result (also read back from its JSON)."""
    sweeps = result["sweeps"]
    methods = list(dict.fromkeys(r["method"] for rows in sweeps.values() for r in rows))
    labels = {k: METHODS[k].label for k in methods}
    bench_figures.fig4_figure(Path(out) / "fig4.png", sweeps, methods, labels)


def _sweep(
    runs: dict[str, list[Run]], axis: str, values: list[int], methods: Sequence[str]
) -> list[Run]:
    rows = []
    for value in values:
        for key in methods:
            case = runs[f"{axis}/{value}/{key}"]
            row = {axis: value, "method": key, **summarize(case)}
            row.pop("centroid_xy")
            if key != "fg" and "fg" in methods:
                row["ratio_to_fg"] = paired_ratio(case, runs[f"{axis}/{value}/fg"])
            if key not in FG_KEYS:
                for fg_key in FG_KEYS:
                    if fg_key in methods:
                        fg = runs[f"{axis}/{value}/{fg_key}"]
                        name = fg_key.replace("-", "_")
                        row[f"{name}_time_saving_pct"] = 100.0 * (1.0 - paired_ratio(fg, case))
                        row[f"{name}_solve_saving_pct"] = 100.0 * (
                            1.0 - paired_ratio(fg, case, "solve_ms")
                        )
            rows.append(row)
    return rows


def _fig4_summary(
    runs: dict[str, list[Run]],
    sweeps: dict[str, list[Run]],
    robots: list[int],
    counts: list[int],
    methods: Sequence[str],
) -> dict[str, Any]:
    """The paper's claims, measured: growth with obstacles, linearity in robots, FG fastest."""
    out: dict[str, Any] = {"time_growth_pct": {}, "robot_fit": {}}
    steps = [(a, b) for a, b in ((1, 2), (2, 7), (1, 7), (0, 7)) if a in counts and b in counts]
    for key in methods:
        out["time_growth_pct"][key] = {
            f"{a}_to_{b}": 100.0
            * (paired_ratio(runs[f"obstacles/{b}/{key}"], runs[f"obstacles/{a}/{key}"]) - 1.0)
            for a, b in steps
        }
        if len(robots) >= 2:
            times = np.array([r["time_ms"] for r in sweeps["robots"] if r["method"] == key])
            slope, intercept = np.polyfit(robots, times, 1)
            fitted = slope * np.asarray(robots) + intercept
            ss_res, ss_tot = np.sum((times - fitted) ** 2), np.sum((times - times.mean()) ** 2)
            out["robot_fit"][key] = {
                "slope_ms_per_robot": float(slope),
                "intercept_ms": float(intercept),
                "r2": float(1.0 - ss_res / ss_tot) if ss_tot > 0 else 1.0,
                "growth_pct": 100.0 * (times[-1] / times[0] - 1.0),
            }
    if "fg" in methods:
        lengths = {(r["obstacles"], r["method"]): r["path_length_m"] for r in sweeps["obstacles"]}
        out["fg_path_longer_pct"] = {
            key: {str(c): 100.0 * (lengths[c, "fg"] / lengths[c, key] - 1.0) for c in counts if c}
            for key in methods
            if key not in FG_KEYS
        }
    rows = sweeps["robots"] + sweeps["obstacles"]
    for fg_key in FG_KEYS:
        if fg_key not in methods:
            continue
        name = fg_key.replace("-", "_")
        out[f"{name}_fastest"] = {
            key: {
                "cases": sum(r["method"] == key for r in rows),
                "fg_faster": sum(
                    r["method"] == key and r[f"{name}_time_saving_pct"] > 0.0 for r in rows
                ),
                "solve_faster": sum(
                    r["method"] == key and r[f"{name}_solve_saving_pct"] > 0.0 for r in rows
                ),
            }
            for key in methods
            if key not in FG_KEYS
        }
    return out


def format_fig4(result: dict[str, Any]) -> str:
    methods = [
        k
        for k in FIG4_METHODS
        if any(r["method"] == k for r in result["sweeps"]["robots"] + result["sweeps"]["obstacles"])
    ]
    s, summary, paper = result["setting"], result["summary"], result["paper"]
    lines = [
        f"Fig. 4: Exp 1 layout, pure kinematic simulation, median of {s['repeats']} "
        "interleaved repeats; time = whole k-loop (ms)"
    ]
    for axis, title in (
        ("robots", "robots (obstacles: Exp 1's 5)"),
        ("obstacles", f"obstacle sets ({s['base_robots']} robots)"),
    ):
        rows = result["sweeps"][axis]
        if not rows:
            continue
        lines.append(f"\nagainst {title}")
        head = f"{axis:>9} |" + "".join(f"{METHODS[k].label + ' ms':>15}" for k in methods)
        others = [k for k in methods if k not in FG_KEYS]
        savers = [k for k in FG_KEYS if k in methods]
        pairs = [(fg_key, k) for fg_key in savers for k in others]
        head += " |" + "".join(f"{_short(f) + ' saves vs ' + _short(k):>18}" for f, k in pairs)
        head += " |" + "".join(f"{'dev ' + _short(k):>10}" for k in methods)
        head += " |" + "".join(f"{'length ' + _short(k):>11}" for k in methods)
        head += " |" + "".join(f"{'goal ' + _short(k):>10}" for k in methods)
        lines.append(head)
        for value in sorted({r[axis] for r in rows}):
            by = {r["method"]: r for r in rows if r[axis] == value}
            line = f"{value:>9} |" + "".join(f"{by[k]['time_ms']:>15.2f}" for k in methods)
            cells = []
            for fg_key, k in pairs:
                ours = f"{by[k][fg_key.replace('-', '_') + '_time_saving_pct']:+.1f}%"
                ref = (
                    _paper_at(paper["fg_time_saving_pct"].get(k), value)
                    if axis == "obstacles"
                    else None
                )
                cells.append(f"{ours + ('' if ref is None else f' ({ref:.1f})'):>18}")
            line += " |" + "".join(cells)
            line += " |" + "".join(f"{by[k]['avg_deviation_m']:>10.4f}" for k in methods)
            line += " |" + "".join(f"{by[k]['path_length_m']:>11.3f}" for k in methods)
            line += " |" + "".join(f"{by[k]['distance_to_goal_m']:>10.1e}" for k in methods)
            lines.append(line)
    lines.append(
        "FG saves vs X: 100 (1 - median t_FG/t_X), FGb: FG banded; (paper) for counts "
        f"{tuple(paper['counts'])} (assumed order)"
    )
    for key, longer in summary.get("fg_path_longer_pct", {}).items():
        ours = ", ".join(f"{c}: {v:+.2f}%" for c, v in longer.items())
        ref = paper["fg_path_longer_pct"].get(key, ())
        counts = "/".join(map(str, paper["counts"]))
        cited = f"  (paper, {counts}: {', '.join(f'{v}%' for v in ref)})" if ref else ""
        lines.append(f"FG path longer than {METHODS[key].label} by {ours}{cited}")
    for key, growth in summary["time_growth_pct"].items():
        if not growth:
            continue
        ours = ", ".join(f"{step.replace('_to_', '->')}: {v:+.1f}%" for step, v in growth.items())
        ref = [
            f"{step.replace('_to_', '->')}: {paper[f'time_growth_{step}_pct'][key]:+.1f}%"
            for step in ("1_to_2", "2_to_7")
            if key in paper[f"time_growth_{step}_pct"]
        ]
        cited = f"  (paper {', '.join(ref)})" if ref else ""
        lines.append(f"time growth with obstacles, {METHODS[key].label}: {ours}{cited}")
    for key, fit in summary["robot_fit"].items():
        lines.append(
            f"time against robots, {METHODS[key].label}: {fit['slope_ms_per_robot']:.4f}"
            f" ms/robot + {fit['intercept_ms']:.2f} ms (R2 {fit['r2']:.3f}),"
            f" {fit['growth_pct']:+.1f}% from {s['robots'][0]} to {s['robots'][-1]}"
        )
    for fg_key in FG_KEYS:
        for key, count in summary.get(f"{fg_key.replace('-', '_')}_fastest", {}).items():
            lines.append(
                f"{METHODS[fg_key].label} faster than {METHODS[key].label}: whole loop in "
                f"{count['fg_faster']} of {count['cases']} cases, planner calls in "
                f"{count['solve_faster']} of {count['cases']}"
            )
    sets = "; ".join(f"{c}: {result['obstacle_sets'][str(c)]}" for c in s["obstacle_counts"])
    lines.append(f"obstacle sets (the paper does not give its subsets): {sets}")
    return "\n".join(lines)


def _fig4_csv(sweeps: dict[str, list[Run]]) -> list[dict[str, Any]]:
    keys = FIG4_CSV_KEYS
    return [
        {
            "sweep": axis,
            "robots": r.get("robots"),
            "obstacles": r.get("obstacles"),
            "method": r["method"],
            **{k: r.get(k) for k in keys},
        }
        for axis, rows in sweeps.items()
        for r in rows
    ]


def _paper_at(values: tuple[float, ...] | None, count: int) -> float | None:
    if values is None or count not in PAPER_FIG4_COUNTS:
        return None
    return values[PAPER_FIG4_COUNTS.index(count)]


def _short(key: str) -> str:
    """A column prefix: ``FG``, ``FGb`` (banded), ``C``, ``P`` (the MPCs' forms), ``H``."""
    label = METHODS[key].label if key in METHODS else key
    return {"fg": "FG", "fg-fast": "FGb"}.get(key) or label.removeprefix("MPC-")[0]
