"""`mrcap bench table3`: the paper's Gazebo trial on the physics world, in closed loop.

The methods are the registry's closed-loop policies (`fg`, `mpc-c:g`, `mpc-p:g`, `hqp`): the same
expert robot pipeline, only the centroid planner differs. Times are the planners' summed
solve time per episode.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics import episode as metrics
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.presets import make_scenario
from policies.catalog import make_policy
from training.experiments.paper import figures as bench_figures
from training.experiments.paper.core import (
    METHODS,
    Run,
    check_counts,
    fmt_num,
    fmt_yes,
    interleave,
    paired_ratio,
    selected,
    setting,
    summarize,
    write_outputs,
)
from training.experiments.paper.published import PAPER_TABLE3
from training.experiments.rollout import run_episode

TABLE3_POLICIES = ("fg", "mpc-c:g", "mpc-p:g", "hqp")
"""Table III's methods (`core.METHODS` keys), each also its ``--policy`` spec (the registry's
closed-loop policies)."""


CLOSED_LOOP_KEYS = (
    "success",
    "avg_deviation_m",
    "max_inter_robot_error_m",
    "path_length_m",
    "distance_to_goal_m",
    "time_to_goal_s",
    "collisions",
    "min_clearance_m",
    "solver_failures",
    "solver_plans",
)
"""Metrics of `run_episode`'s record (see `mrcap_env.metrics.spec.METRICS`) kept per run."""
HARDWARE_SCENARIOS = ("hw-disturbance", "hw-obstacles", "hw-failure")
PAPER_HARDWARE_GOAL_M = 0.01
"""Fig. 5: the goal is reached within 1 cm in all three hardware trials."""


def closed_loop_run(key: str, env: TransportEnv, mode: str, reference: str, seed: int) -> Run:
    """One episode of a method on `env`; metrics, the inter-robot error over time, the path."""
    policy = make_policy(key, env.scenario, mode=mode, reference=reference)
    episode = run_episode(env, policy, seed)
    trace = episode.trace
    errors = [
        metrics.max_inter_robot_error(trace.robot_xy[[0, t]], trace.alive[[0, t]])
        for t in range(len(trace.times))
    ]
    return {
        **{k: episode.metrics[k] for k in CLOSED_LOOP_KEYS},
        "time_ms": 1e3 * episode.metrics["optimization_time_s"],
        "times_s": trace.times.tolist(),
        "inter_robot_error_m": errors,
        "centroid_xy": trace.centroid_xy.tolist(),
    }


def _measure(args: argparse.Namespace, scenarios: list[str], desc: str) -> dict[str, list[Run]]:
    """Interleaved closed-loop runs of every (scenario, method) case."""
    envs = {name: TransportEnv(_scenario(name, args)) for name in scenarios}
    keys = selected(args.methods, TABLE3_POLICIES)
    cases = {
        f"{name}/{key}": (
            lambda env=env, key=key: closed_loop_run(key, env, args.mode, args.reference, args.seed)
        )
        for name, env in envs.items()
        for key in keys
    }
    runs = interleave(cases, args.repeats, args.warmup, args.seed, args.quiet, desc)
    for env in envs.values():
        env.close()
    return runs


def _scenario(name: str, args: argparse.Namespace) -> Scenario:
    """The preset, with ``--goal-tolerance`` if given (the episode ends once within it) and
    ``--noise`` unless it is ``none`` (a noiseless preset stays exactly the preset)."""
    overrides: dict[str, Any] = {}
    if args.goal_tolerance is not None:
        overrides["goal_tolerance"] = args.goal_tolerance
    if getattr(args, "noise", "none") != "none":
        overrides["noise"] = args.noise
    return make_scenario(name, **overrides)


def _rows(runs: dict[str, list[Run]], scenario: str, paper: dict[str, dict]) -> list[Run]:
    rows = []
    for case, case_runs in runs.items():
        name, _, key = case.partition("/")
        if name != scenario:
            continue
        row = {"method": key, "label": METHODS[key].label, **summarize(case_runs)}
        if key != "fg" and f"{name}/fg" in runs:
            row["ratio_to_fg"] = paired_ratio(case_runs, runs[f"{name}/fg"])
        row["paper"] = paper.get(key, {})
        rows.append(row)
    return rows


CSV_KEYS = (*CLOSED_LOOP_KEYS, "time_ms", "ratio_to_fg")
"""Columns of table3.csv and hardware.csv after the method (then the paper's values)."""


def _csv(rows: list[Run], **extra: Any) -> list[dict[str, Any]]:
    keys = CSV_KEYS
    return [
        {
            **extra,
            "method": r["method"],
            **{k: r.get(k) for k in keys},
            **{f"paper_{k}": v for k, v in r["paper"].items()},
        }
        for r in rows
    ]


# --------------------------------------------------------------------------- table3


def table3(args: argparse.Namespace) -> dict[str, Any]:
    """Table III: the Gazebo trial `exp2` on the physics world, in closed loop."""
    check_counts(args)
    runs = _measure(args, [args.scenario], "table3")
    rows = _rows(runs, args.scenario, PAPER_TABLE3)
    result = {
        "command": "table3",
        "setting": setting(
            args,
            scenario=args.scenario,
            mode=args.mode,
            reference=args.reference,
            goal_tolerance=_scenario(args.scenario, args).goal_tolerance,
            noise=getattr(args, "noise", "none"),
        ),
        "rows": rows,
        "paper_hqp": PAPER_TABLE3["hqp"],
    }
    print(format_table3(result))
    write_outputs(args.out, "table3", result, _csv(rows))
    draw_table3(args.out, result)
    return result


def draw_table3(out: str | Path, result: dict[str, Any]) -> None:
    """TABLE3.png from a `table3` result (also read back from its JSON)."""
    s = result["setting"]
    scenario = make_scenario(s["scenario"], goal_tolerance=s["goal_tolerance"])
    bench_figures.table3_figure(Path(out) / "table3.png", result["rows"], scenario)


TABLE3_ROWS = {
    "avg_deviation_m": "average deviation [m]",
    "max_inter_robot_error_m": "max inter-robot error [m]",
    "path_length_m": "path length [m]",
    "distance_to_goal_m": "distance to goal [m]",
}
"""Table III's metric rows beside the paper's: metric key -> the paper's wording."""


def format_table3(result: dict[str, Any]) -> str:
    s, rows = result["setting"], result["rows"]
    # The paper's HQP figure gets its own column only when HQP was not run beside it.
    extra = not any(r["method"] == "hqp" for r in rows)
    lines = [
        f"Table III: '{s['scenario']}' on the physics world, closed loop ({s['mode']} mode, "
        f"{s['reference']} reference, noise {s.get('noise', 'none')}), median time of "
        f"{s['repeats']} repeats; ours (paper)",
        f"{'':<26}" + "".join(f"{r['label']:>20}" for r in rows) + (f"{'HQP [5]':>10}" * extra),
    ]
    for key, label in TABLE3_ROWS.items():
        cells = "".join(
            f"{r[key]:.4g} ({fmt_num(r['paper'].get(key), '.3f')})".rjust(20) for r in rows
        )
        hqp = f"{fmt_num(result['paper_hqp'].get(key), '.3f'):>10}" if extra else ""
        lines.append(f"{label:<26}{cells}{hqp}")
    lines.append(
        f"{'optimisation time [ms]':<26}" + "".join(f"{r['time_ms']:>20.2f}" for r in rows)
    )
    lines.append(
        f"{'time to goal [s]':<26}"
        + "".join(f"{fmt_num(r['time_to_goal_s'], '.1f'):>20}" for r in rows)
    )
    lines.append(
        f"{'success / collisions':<26}"
        + "".join(f"{fmt_yes(r['success']) + ' / ' + str(r['collisions']):>20}" for r in rows)
    )
    lines.append(
        "average deviation: mean distance to the straight start-goal segment "
        "(mrcap_env.metrics.episode.average_deviation_from_path)"
    )
    return "\n".join(lines)


# --------------------------------------------------------------------------- hardware


def hardware(args: argparse.Namespace) -> dict[str, Any]:
    """The three hardware trials (Fig. 5) on the physics world, for every method."""
    check_counts(args)
    runs = _measure(args, list(HARDWARE_SCENARIOS), "hardware")
    trials = {name: _rows(runs, name, {}) for name in HARDWARE_SCENARIOS}
    result = {
        "command": "hardware",
        "setting": setting(
            args,
            mode=args.mode,
            reference=args.reference,
            goal_tolerance={
                name: _scenario(name, args).goal_tolerance for name in HARDWARE_SCENARIOS
            },
            noise=getattr(args, "noise", "none"),
        ),
        "trials": trials,
        "paper": {"distance_to_goal_m_below": PAPER_HARDWARE_GOAL_M},
    }
    print(format_hardware(result))
    csv_rows = [line for name, rows in trials.items() for line in _csv(rows, trial=name)]
    write_outputs(args.out, "hardware", result, csv_rows)
    draw_hardware(args.out, result)
    return result


def draw_hardware(out: str | Path, result: dict[str, Any]) -> None:
    """HARDWARE.png from a `hardware` result (also read back from its JSON)."""
    scenarios = {name: make_scenario(name) for name in result["trials"]}
    bench_figures.hardware_figure(Path(out) / "hardware.png", result["trials"], scenarios)


def format_hardware(result: dict[str, Any]) -> str:
    s = result["setting"]
    lines = [
        f"Fig. 5 trials on the physics world, closed loop ({s['mode']} mode, {s['reference']} "
        f"reference, noise {s.get('noise', 'none')}), median time of {s['repeats']} repeats; "
        f"paper: goal within {PAPER_HARDWARE_GOAL_M:.2f} m in all three",
        f"{'trial':<16}{'method':<11}{'goal m':>8}{'< 1 cm':>8}{'max IRE m':>11}{'dev m':>8}"
        f"{'length m':>10}{'clear m':>9}{'coll.':>6}{'success':>9}{'time ms':>9}",
    ]
    for name, rows in result["trials"].items():
        for r in rows:
            lines.append(
                f"{name:<16}{r['label']:<11}{r['distance_to_goal_m']:>8.4f}"
                f"{fmt_yes(r['distance_to_goal_m'] < PAPER_HARDWARE_GOAL_M):>8}"
                f"{r['max_inter_robot_error_m']:>11.4f}{r['avg_deviation_m']:>8.4f}"
                f"{r['path_length_m']:>10.3f}{fmt_num(r['min_clearance_m'], '.3f'):>9}"
                f"{r['collisions']:>6}{fmt_yes(r['success']):>9}{r['time_ms']:>9.2f}"
            )
    lines.append(
        "IRE: inter-robot error; dev: mean distance to the straight start-goal segment; "
        "clear: smallest surface clearance"
    )
    return "\n".join(lines)
