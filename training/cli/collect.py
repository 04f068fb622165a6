"""`mrcap collect`: roll out a policy and save demonstrations (`training.learning.collection`,
the folder and `--resume`: `training.learning.collection_folder`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mrcap_env.errors import UsageError
from mrcap_env.scenario.presets import PRESETS
from mrcap_env.world.batch import MAX_TEAMS
from training.cli import options
from training.learning.collection import CollectSpec, Noise, collect
from training.learning.collection_folder import collect_to_folder
from training.learning.demos import DATA_FILE, Demonstrations


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `collect` to the `mrcap` parser."""
    p = sub.add_parser(
        "collect", help="roll out a policy and save demonstrations (NPZ or a Minari dataset)"
    )
    p.add_argument("--policy", default="fg", help="policy spec [fg]")
    p.add_argument(
        "--scenario",
        default="random",
        help=f"a preset ({', '.join(sorted(PRESETS))}) or a scenario file [random]",
    )
    options.add_episodes(p, episodes=10, seed=1000)
    options.add_action_mode(p)
    options.add_mode(p, default="continuous", help="expert robot controller [continuous]")
    p.add_argument(
        "--noise-std",
        type=options.nonnegative_float,
        nargs="+",
        action=options.LowHigh,
        default=[0.0],
        metavar="STD",
        help="exploration noise std, or a LOW HIGH range drawn per episode [0]",
    )
    p.add_argument(
        "--noise-correlation",
        type=options.unit_interval,
        nargs="+",
        default=[0.0],
        metavar="RHO",
        help="AR(1) correlation of the noise, one drawn per episode [0]",
    )
    options.add_set_option(p)
    p.add_argument(
        "--batch",
        type=options.bounded_int(MAX_TEAMS, "MAX_TEAMS"),
        default=16,
        help="episodes run together as the teams of one batched world (1: the single env) [16]",
    )
    options.add_backend(
        p,
        default="local",
        workers=None,
        workers_help="local: worker processes [1]; ray: tasks at once [every CPU]",
    )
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
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted collection in --out, or add seeds to a finished one, "
        "keeping every episode it has (same spec only; npz)",
    )
    options.add_quiet(p)
    p.set_defaults(func=run_collect)


def run_collect(args: argparse.Namespace) -> Demonstrations:
    """Collect the episodes, write the folder, print one line."""
    overrides = options.parse_set(args.set)
    scenario = options.scenario_with_overrides(args.scenario, overrides)  # a bad value fails here
    noise = Noise(
        std=(args.noise_std[0], args.noise_std[-1]), correlation=tuple(args.noise_correlation)
    )
    spec = CollectSpec(
        scenario=args.scenario,
        policy=args.policy,
        action_mode=args.action_mode,
        mode=args.mode,
        noise=noise,
        overrides=tuple(overrides.items()),
        batch=args.batch,
    )
    seeds = range(args.seed, args.seed + args.episodes)
    if args.format == "minari":  # a taken or malformed id fails before the collection
        from training.learning.minari_export import check_new_dataset, write_minari

        if args.resume:
            raise UsageError("--resume applies to --format npz only")
        check_new_dataset(args.out)
        demos = collect(spec, seeds, workers=args.workers, progress=not args.quiet,
                        backend=args.backend, address=args.address)  # fmt: skip
        dataset = write_minari(demos, args.out, scenario, args.action_mode,
                               algorithm_name=args.policy)  # fmt: skip
        path: object = f"Minari dataset {args.out!r} ({dataset.spec.data_path})"
    else:
        try:
            options.output_dir(args.out)
        except argparse.ArgumentTypeError as error:
            raise UsageError(f"--out: {error}") from None
        demos = collect_to_folder(spec, seeds, args.out, resume=args.resume,
                                  workers=args.workers, progress=not args.quiet,
                                  backend=args.backend, address=args.address)  # fmt: skip
        path = Path(args.out) / DATA_FILE
    meta = demos.metadata
    print(
        f"{demos.n_episodes} episodes, {demos.n_steps} steps, success "
        f"{meta['success_rate']:.0%}, {meta['wall_time_s']:.1f} s: wrote {path}"
    )
    return demos
