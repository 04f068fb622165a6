"""`mrcap scoreboard`: every policy on the same seeds, scored against a reference policy.

The table's columns are defined in `training.experiments.scoreboard`.
"""

from __future__ import annotations

import argparse
from typing import Any

from mrcap_env.scenario.presets import PRESETS
from mrcap_env.world.batch import MAX_TEAMS
from training.cli import options
from training.experiments.scoreboard import MAX_BOOTSTRAP, run_scoreboard


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `scoreboard` to the `mrcap` parser."""
    p = sub.add_parser("scoreboard", help="score policies against the expert on the same seeds")
    p.add_argument(
        "--policies",
        type=options.spec_list,
        required=True,
        help="comma-separated specs, e.g. fg,bc:runs/X; a glob in a folder names the runs of "
        "several training seeds (bc:runs/bc-s*), scored together",
    )
    p.add_argument(
        "--scenario",
        default="random",
        help=f"a preset ({', '.join(sorted(PRESETS))}) or a scenario file [random]",
    )
    options.add_episodes(p, episodes=50, seed=0)
    p.add_argument(
        "--reference-policy",
        default="fg",
        metavar="SPEC",
        help="the policy the others are compared with [fg]",
    )
    p.add_argument(
        "--reference",
        dest="reference_policy",
        action=options.DeprecatedAlias,
        alias_of="--reference-policy",
    )
    options.add_mode(p, default="continuous", help="expert robot controller [continuous]")
    options.add_action_mode(p, help="action mode of the non-learned policies [wheels]")
    options.add_set_option(p)
    p.add_argument(
        "--bootstrap",
        type=options.bounded_int(MAX_BOOTSTRAP, "MAX_BOOTSTRAP"),
        default=2000,
        help=f"bootstrap resamples, at most {MAX_BOOTSTRAP:,} [2000]",
    )
    p.add_argument(
        "--gifs", type=options.nonnegative_int, default=0, help="failure animations per policy [0]"
    )
    options.add_backend(
        p,
        default="local",
        workers=1,
        workers_help="worker processes, or Ray tasks at once with --backend ray [1]",
    )
    p.add_argument(
        "--batch",
        type=options.bounded_int(MAX_TEAMS, "MAX_TEAMS"),
        default=10,
        help="episodes run together as the teams of one batched world (1: the single env) [10]",
    )
    p.add_argument(
        "--out", type=options.output_dir, default="results/scoreboard", help="output folder"
    )
    options.add_quiet(p)
    p.set_defaults(func=scoreboard)


def scoreboard(args: argparse.Namespace) -> dict[str, Any]:
    """Run the scoreboard of the parsed arguments."""
    overrides = options.parse_set(args.set)
    options.scenario_with_overrides(args.scenario, overrides)  # a bad value fails here
    return run_scoreboard(
        policies=args.policies,
        scenario=args.scenario,
        episodes=args.episodes,
        seed=args.seed,
        reference=args.reference_policy,
        mode=args.mode,
        action_mode=args.action_mode,
        overrides=overrides,
        bootstrap=args.bootstrap,
        gifs=args.gifs,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        out=args.out,
        quiet=args.quiet,
        batch=args.batch,
    )
