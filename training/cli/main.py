"""The `mrcap` command line: `evaluate` a policy, run the `demo`."""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics.episode import summarize_many
from mrcap_env.metrics.spec import group_keys, table_rows
from mrcap_env.scenario.presets import PRESETS, make_scenario
from policies.catalog import make_policy, names
from training.common.atomic import atomic_write
from training.common.plotting import plot_trajectory, write_animation
from training.experiments.rollout import Episode, run_episode

SUBCOMMAND_MODULES = (
    "training.cli.bench",
    "training.experiments.simulate",
    "training.cli.scenario",
    "training.cli.sweep",
    "training.learning.demos",
    "training.cli.train",
    "training.experiments.scoreboard",
)
"""Modules that define `add_parser(subparsers)`."""

TABLE_KEYS = table_rows(group_keys("episode", "run"))
"""(key, label, fmt) of `mrcap evaluate`'s table: the text-table metrics of a physics rollout."""


def _jsonable(value: Any) -> Any:
    """Strict JSON: NaN and inf become null."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    return value


def write_json(path: str | Path, data: Any) -> None:
    """Write strict JSON atomically."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        json.dump(_jsonable(data), f, indent=2)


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


def evaluate(args: argparse.Namespace) -> dict[str, Any]:
    """Roll out a policy for several seeded episodes; print a table and write the files."""
    scenario = make_scenario(args.scenario)
    render = "rgb_array" if (args.gif or args.png) else None
    env = TransportEnv(scenario, render_mode=render, action_mode=args.action_mode)
    policy = make_policy(
        args.policy,
        scenario,
        action_mode=args.action_mode,
        mode=args.mode,
        reference=args.reference,
    )
    episodes: list[Episode] = []
    for i in tqdm(
        range(args.episodes),
        desc=f"{args.policy} on {args.scenario}",
        unit="ep",
        disable=args.quiet,
    ):
        episodes.append(run_episode(env, policy, args.seed + i, record=bool(args.gif) and i == 0))
    records = [e.metrics for e in episodes]
    summary = summarize_many(records)
    print(
        f"{args.policy} ({args.mode} mode) on {args.scenario}, {args.episodes} episode(s), "
        f"seed {args.seed}:"
    )
    print(format_table(summary))
    result = {
        "policy": args.policy,
        "mode": args.mode,
        "scenario": args.scenario,
        "seed": args.seed,
        "episodes": records,
        "summary": summary,
    }
    if args.json:
        write_json(args.json, result)
    first = episodes[0]
    if args.png:
        trace = first.trace
        plot_trajectory(
            args.png,
            obstacles=trace.obstacles,
            start=trace.start_xy,
            goal=trace.goal_xy,
            centroid_xy=trace.centroid_xy,
            robot_xy=trace.robot_xy,
            planned_paths=first.planned_paths[::4],
            safety_radius=scenario.planner_system_radius,
            title=f"{args.policy} ({args.mode}) on {args.scenario}",
            metrics={
                label: first.metrics[key] for key, label, _ in TABLE_KEYS if key in first.metrics
            },
        )
    if args.gif:
        write_animation(args.gif, first.frames, fps=10)
    for path in (args.json, args.png, args.gif):
        if path:
            print(f"wrote {path}")
    env.close()
    return result


def demo(args: argparse.Namespace) -> None:
    """The main job: the expert on the default scenario, metrics, a plot and an animation."""
    out = Path(args.out)
    ns = argparse.Namespace(
        policy="fg",
        scenario=args.scenario,
        episodes=1,
        seed=args.seed,
        mode=args.mode,
        action_mode="wheels",
        quiet=False,
        reference="corridor",
        json=str(out / "demo.json"),
        png=str(out / "demo.png"),
        gif=str(out / "demo.gif"),
    )
    evaluate(ns)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mrcap", description=__doc__)
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)

    ev = sub.add_parser("evaluate", help="evaluate a policy on seeded episodes")
    ev.add_argument("--policy", default="fg", help=f"policy spec, one of {names()} [fg]")
    ev.add_argument("--scenario", default="exp1", help=f"preset name, one of {sorted(PRESETS)}")
    ev.add_argument("--episodes", type=int, default=1, help="number of episodes [1]")
    ev.add_argument("--seed", type=int, default=0, help="seed of the first episode [0]")
    ev.add_argument(
        "--mode",
        choices=("paper", "continuous"),
        default="paper",
        help="expert robot controller [paper]",
    )
    ev.add_argument(
        "--reference",
        choices=("corridor", "straight"),
        default="corridor",
        help="expert reference path: grid corridor or the paper's straight line",
    )
    ev.add_argument(
        "--action-mode",
        choices=("wheels", "twist"),
        default="wheels",
        help="env action mode [wheels]",
    )
    ev.add_argument("--json", help="write per-episode records and a summary here")
    ev.add_argument("--png", help="write a trajectory plot of the first episode here")
    ev.add_argument("--gif", help="write an animation of the first episode here (.gif/.mp4)")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(func=evaluate)

    de = sub.add_parser("demo", help="run the expert on the default scenario, write results")
    de.add_argument("--scenario", default="exp1", help="preset name [exp1]")
    de.add_argument("--mode", choices=("paper", "continuous"), default="paper")
    de.add_argument("--seed", type=int, default=0)
    de.add_argument("--out", default="results", help="output folder [results]")
    de.set_defaults(func=demo)

    # Each of these modules adds its own subcommands (imported here: they use this module).
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "episodes", 1) < 1:
        parser.error("--episodes must be >= 1")
    try:
        args.func(args)
    except (ValueError, TypeError, FileNotFoundError, RuntimeError) as error:
        if args.debug:
            raise
        print(f"mrcap: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
