"""`mrcap collect`: roll out a policy and save demonstrations (`training.learning.demos`)."""

from __future__ import annotations

import argparse

from mrcap_env.scenario.presets import PRESETS, make_scenario
from training.cli import options
from training.learning.demos import CollectSpec, Demonstrations, Noise, collect
from training.learning.hyperparams import scenario_overrides


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `collect` to the `mrcap` parser."""
    p = sub.add_parser(
        "collect", help="roll out a policy and save demonstrations (NPZ or a Minari dataset)"
    )
    p.add_argument("--policy", default="fg", help="policy spec [fg]")
    p.add_argument("--scenario", default="random", help=f"one of {sorted(PRESETS)} [random]")
    options.add_episodes(p, episodes=10, seed=1000)
    options.add_action_mode(p)
    options.add_mode(p, default="continuous", help="expert robot controller [continuous]")
    p.add_argument(
        "--noise-std",
        type=float,
        nargs="+",
        default=[0.0],
        metavar="STD",
        help="exploration noise std, or a LOW HIGH range drawn per episode [0]",
    )
    p.add_argument(
        "--noise-correlation",
        type=float,
        nargs="+",
        default=[0.0],
        metavar="RHO",
        help="AR(1) correlation of the noise, one drawn per episode [0]",
    )
    options.add_set_option(p)
    p.add_argument("--workers", type=options.positive_int, default=1, help="worker processes [1]")
    p.add_argument(
        "--format",
        choices=("npz", "minari"),
        default="npz",
        help="npz: a folder (demos.npz, metadata.json); minari: a Minari dataset, --out its id "
        "(under MINARI_DATASETS_PATH; needs the ecosystem extra) [npz]",
    )
    p.add_argument(
        "--out", required=True, help="output folder, or with --format minari the dataset id"
    )
    options.add_quiet(p)
    p.set_defaults(func=run_collect)


def run_collect(args: argparse.Namespace) -> Demonstrations:
    """Collect the episodes, write the folder, print one line."""
    noise = Noise(
        std=(args.noise_std[0], args.noise_std[-1]), correlation=tuple(args.noise_correlation)
    )
    spec = CollectSpec(
        scenario=args.scenario,
        policy=args.policy,
        action_mode=args.action_mode,
        mode=args.mode,
        noise=noise,
        overrides=tuple(scenario_overrides(args).items()),
    )
    if args.format == "minari":  # a taken or malformed id fails before the collection
        from training.learning.minari_export import check_new_dataset

        check_new_dataset(args.out)
    demos = collect(
        spec,
        range(args.seed, args.seed + args.episodes),
        workers=args.workers,
        progress=not args.quiet,
    )
    if args.format == "minari":
        from training.learning.minari_export import write_minari

        dataset = write_minari(
            demos,
            args.out,
            make_scenario(args.scenario, **dict(spec.overrides)),
            args.action_mode,
            algorithm_name=args.policy,
        )
        path = f"Minari dataset {args.out!r} ({dataset.spec.data_path})"
    else:
        path = demos.save(args.out)
    meta = demos.metadata
    print(
        f"{demos.n_episodes} episodes, {demos.n_steps} steps, success "
        f"{meta['success_rate']:.0%}, {meta['wall_time_s']:.1f} s: wrote {path}"
    )
    return demos
