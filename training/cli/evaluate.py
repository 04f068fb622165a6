"""`mrcap evaluate`: roll out a policy for seeded episodes; a table, JSON, a plot, a GIF."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from tqdm import tqdm

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics.episode import summarize_many
from mrcap_env.scenario.presets import PRESETS
from policies.catalog import make_policy, names
from training.cli import options
from training.cli.tables import format_table, shown_metrics
from training.common.jsonio import write_json
from training.common.plotting import plot_trajectory, write_animation
from training.experiments.rollout import Episode, run_episode


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `evaluate` to the `mrcap` parser."""
    p = sub.add_parser("evaluate", help="evaluate a policy on seeded episodes")
    p.add_argument("--policy", default="fg", help=f"policy spec, one of {names()} [fg]")
    p.add_argument(
        "--scenario",
        default="exp1",
        help=f"preset name, one of {sorted(PRESETS)}, or a scenario file [exp1]",
    )
    options.add_set_option(p)
    options.add_episodes(p, episodes=1, seed=0)
    options.add_mode(p)
    options.add_reference(p)
    options.add_action_mode(p)
    p.add_argument(
        "--json", type=options.output_file, help="write per-episode records and a summary here"
    )
    p.add_argument(
        "--png", type=options.output_file, help="write a trajectory plot of the first episode here"
    )
    p.add_argument(
        "--gif",
        type=options.output_file,
        help="write an animation of the first episode here (.gif/.mp4)",
    )
    options.add_quiet(p)
    p.set_defaults(func=evaluate)


def evaluate(args: argparse.Namespace) -> dict[str, Any]:
    """Roll out a policy for several seeded episodes; print a table and write the files."""
    options.distinct_outputs(args, "json", "png", "gif")
    scenario = options.scenario_with_overrides(args.scenario, options.parse_set(args.set))
    render = "rgb_array" if (args.gif or args.png) else None
    env = TransportEnv(scenario, render_mode=render, action_mode=args.action_mode)
    policy = make_policy(
        args.policy,
        scenario,
        action_mode=args.action_mode,
        mode=args.mode,
        reference=args.reference,
    )
    if "torch" in sys.modules:  # a learned policy: one forward pass per step, on one thread
        import torch

        torch.set_num_threads(1)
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
            metrics=shown_metrics(first.metrics),
        )
    if args.gif:
        write_animation(args.gif, first.frames, fps=10)
    for path in (args.json, args.png, args.gif):
        if path:
            print(f"wrote {path}")
    env.close()
    return result
