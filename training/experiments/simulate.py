"""`mrcap simulate FILE`: one episode of a scenario, in the paper's pure simulation or on physics.

| `--world` | what runs | planner parameters |
|---|---|---|
| `kinematic` | `policies.kinematic.run.run_scenario`: point obstacles (the centres), the staged pivot/arc/translate motion of the scenario's formation and wheels, the straight reference | `kinematic_params`: the paper's |
| `physics` | the Pymunk world (`TransportEnv`) with the expert in closed loop (`run_episode`) | `planner_params`, as `mrcap evaluate` |

Both take the scenario's planner overrides (an MPC's in `planner.mpc`), and the planner of
`--policy` (`fg`, `mpc-c`, `mpc-p`, the MPCs optionally `:g` or `:gf`; every name of
`policies.planning.factory.PLANNERS`). The kinematic world is
`policies.kinematic.run.run_scenario`, the run a `mrcap sweep` trial and `mrcap bench` make;
its record has the per-episode keys of `mrcap evaluate` and `KINEMATIC_KEYS`. Kinematic
times are plan times k Ts, the planner's motion model; its optimisation time is the wall time
of the whole k-loop (the paper's measure, as in `mrcap bench`).
"""  # noqa: E501

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import Any

import numpy as np

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics.spec import table_rows
from mrcap_env.scenario.config import Scenario
from policies.catalog import make_policy
from policies.kinematic.run import KINEMATIC_KEYS, KinematicRun, kinematic_params, run_scenario
from policies.planning.factory import PLANNERS, method_choices, parse_method
from training.cli.main import TABLE_KEYS, write_json
from training.cli.scenario import check_planner, read_scenario
from training.common.plotting import plot_trajectory
from training.experiments.rollout import Episode, run_episode

WORLDS = ("kinematic", "physics")
POLICIES = tuple(PLANNERS)
"""The `--policy` names: every centroid planner."""


def run_kinematic(scenario: Scenario, policy: str = "fg", *, seed: int = 0) -> KinematicRun:
    """One pure-simulation episode of `scenario` with the planner of `policy`
    (`policies.kinematic.run.run_scenario`, after checking the scenario's planner section).

    Args:
        scenario: The scenario; a random `layout` is drawn from `seed` as `TransportEnv`
            draws it at `reset(seed=seed)`.
        policy: `fg`, `mpc-c` or `mpc-p` (the MPCs optionally `:g` or `:gf`).
        seed: Seed of a random layout.
    """
    _check_policy(policy)
    check_planner(scenario)
    return run_scenario(scenario, policy, seed=seed)


def run_physics(
    scenario: Scenario, policy: str = "fg", *, seed: int = 0, mode: str = "paper",
    reference: str = "corridor",
) -> tuple[Episode, Any]:  # fmt: skip
    """One closed-loop episode of the expert with the planner of `policy` on the physics world.

    Returns:
        The episode (`run_episode`) and the policy.
    """
    _check_policy(policy)
    check_planner(scenario)
    env = TransportEnv(scenario)
    try:
        agent = make_policy(policy, scenario, mode=mode, reference=reference)
        return run_episode(env, agent, seed), agent
    finally:
        env.close()


def simulate_command(args: argparse.Namespace) -> dict[str, Any]:
    """`mrcap simulate`: run, print the metrics, write the JSON record and the plot."""
    scenario = read_scenario(args.file)
    head = {"file": args.file, "scenario": scenario.name, "world": args.world,
            "policy": args.policy, "seed": args.seed}  # fmt: skip
    if args.world == "kinematic":
        if args.mode is not None or args.reference is not None:
            raise ValueError("--mode and --reference apply to the physics world only")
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


def format_record(record: dict[str, Any]) -> str:
    """A two-column text table of one episode's metrics."""
    lines = []
    for key, label, fmt in table_rows(record):
        value = record[key]
        finite = isinstance(value, bool | int) or (value is not None and np.isfinite(value))
        lines.append(f"  {label:<26} {fmt.format(value) if finite else 'n/a':>12}")
    return "\n".join(lines)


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
    p.add_argument("--seed", type=int, default=0, help="seed of a random layout [0]")
    p.add_argument(
        "--mode",
        choices=("paper", "continuous"),
        help="physics world: the expert's robot controller [paper]",
    )
    p.add_argument(
        "--reference",
        choices=("corridor", "straight"),
        help="physics world: the expert's reference path [corridor]",
    )
    p.add_argument("--json", help="write the episode's record here")
    p.add_argument("--png", help="write a trajectory plot here")
    p.set_defaults(func=simulate_command)


# --------------------------------------------------------------------------- helpers


def _check_policy(policy: str) -> None:
    try:
        parse_method(policy)
    except ValueError:
        raise ValueError(f"--policy {policy!r}: choose {method_choices()}") from None


def _plot(path: str, scenario: Scenario, record: dict[str, Any], run: Any) -> None:
    shown = {label: record[key] for key, label, _ in TABLE_KEYS if key in record}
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


__all__ = ["KINEMATIC_KEYS", "KinematicRun", "kinematic_params", "run_kinematic", "run_physics"]
