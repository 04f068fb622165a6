"""`mrcap simulate FILE`: one episode of a scenario file (`training.experiments.simulate`)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import Any

from mrcap_env.errors import UsageError
from mrcap_env.scenario.config import Scenario
from training.cli import options
from training.cli.tables import format_record, shown_metrics
from training.common.jsonio import write_json
from training.common.plotting import plot_trajectory
from training.experiments.simulate import WORLDS, KinematicRun, run_kinematic, run_physics


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `simulate` to the `mrcap` parser."""
    p = sub.add_parser("simulate", help="run one episode of a scenario file")
    p.add_argument("file", metavar="FILE", help="scenario file (.yaml, .yml, .json) or preset")
    p.add_argument(
        "--world",
        choices=WORLDS,
        default="kinematic",
        help="the paper's pure kinematic simulation or the physics world [kinematic]",
    )
    p.add_argument(
        "--policy", default="fg", help="planner: fg, mpc-c or mpc-p (MPC: also :g or :gf) [fg]"
    )
    p.add_argument("--seed", type=options.seed_value, default=0, help="seed of a random layout [0]")
    options.add_mode(p, default=None, help="physics world: the expert's robot controller [paper]")
    options.add_reference(
        p, default=None, help="physics world: the expert's reference path [corridor]"
    )
    options.add_set_option(p)
    p.add_argument("--json", type=options.output_file, help="write the episode's record here")
    p.add_argument("--png", type=options.output_file, help="write a trajectory plot here")
    p.set_defaults(func=simulate_command)


def simulate_command(args: argparse.Namespace) -> dict[str, Any]:
    """`mrcap simulate`: run, print the metrics, write the JSON record and the plot."""
    options.distinct_outputs(args, "json", "png")
    # The kinematic world checks only what it uses (`Scenario.checks`).
    checks = "kinematic" if args.world == "kinematic" else None
    scenario = options.scenario_with_overrides(args.file, options.parse_set(args.set), checks)
    head = {"file": args.file, "scenario": scenario.name, "world": args.world,
            "policy": args.policy, "seed": args.seed}  # fmt: skip
    if args.world == "kinematic":
        if args.mode is not None or args.reference is not None:
            raise UsageError("--mode and --reference apply to the physics world only")
        run = run_kinematic(scenario, args.policy, seed=args.seed)
        shift = None if run.disturbance is None else dataclasses.asdict(run.disturbance)
        record = {**head, "planner": dataclasses.asdict(run.params), "disturbance": shift,
                  "notes": run.notes, **run.record}  # fmt: skip
        for note in run.notes:
            print(f"mrcap: note: {note}", file=sys.stderr)
    else:
        mode, reference = args.mode or "paper", args.reference or "corridor"
        episode, agent = run_physics(scenario, args.policy, seed=args.seed, mode=mode,
                                     reference=reference)  # fmt: skip
        record = {**head, "mode": mode, "reference": reference,
                  "planner": dataclasses.asdict(agent.params), **episode.metrics}  # fmt: skip
    print(f"{args.policy} on {scenario.name} ({args.world} world), seed {args.seed}:")
    print(format_record(record))
    if args.json:
        write_json(args.json, record)
    if args.png:
        _plot(args.png, scenario, record, run if args.world == "kinematic" else episode)
    for path in (args.json, args.png):
        if path:
            print(f"wrote {path}")
    return record


def _plot(path: str, scenario: Scenario, record: dict[str, Any], run: Any) -> None:
    shown = shown_metrics(record)
    title = f"{record['policy']} on {scenario.name} ({record['world']} world)"
    if isinstance(run, KinematicRun):
        plans = [plan[k:] for k, plan in enumerate(run.result.plans_xy)][::4]
        plot_trajectory(path, obstacles=run.obstacles, start=run.start, goal=run.goal,
                        centroid_xy=run.result.centroid_poses[:, :2],
                        robot_xy=run.result.robot_poses[..., :2], planned_paths=plans,
                        safety_radius=run.params.system_radius, title=title,
                        metrics=shown)  # fmt: skip
        return
    trace = run.trace
    plot_trajectory(path, obstacles=trace.obstacles, start=trace.start_xy, goal=trace.goal_xy,
                    centroid_xy=trace.centroid_xy, robot_xy=trace.robot_xy,
                    safety_radius=scenario.planner_system_radius, title=title,
                    metrics=shown)  # fmt: skip
