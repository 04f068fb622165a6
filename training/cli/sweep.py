"""`mrcap sweep SPACE --out DIR`: the command line of `training.experiments.sweep.run`."""

from __future__ import annotations

import argparse
import sys

from training.cli import options


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subcommand to the `mrcap` parser."""
    sw = sub.add_parser(
        "sweep",
        help="parameter search / evaluation sweep over a space file, on Ray",
        description="Run every trial of a space file (parameter sets x scenarios x seeds) as "
        "Ray tasks, append each to OUT/results.csv as it finishes, then print a summary and "
        "write configs.csv, summary.json, tradeoff.png and best.yaml (a scenario file with the "
        "best parameters). Example spaces: examples/sweeps/table2-*.yaml.",
    )
    sw.add_argument("space", help="space file (YAML or JSON)")
    sw.add_argument(
        "--out", type=options.output_dir, required=True, help="output folder, e.g. sweeps/NAME"
    )
    sw.add_argument(
        "--resume",
        action="store_true",
        help="continue OUT/results.csv, skipping the trials it holds",
    )
    options.add_backend(
        sw,
        default="ray",
        workers=None,
        workers_help="trials at once: local processes, or Ray tasks (local Ray: its CPUs) "
        "[ray: every core; local: 1]",
    )
    sw.add_argument(
        "--force",
        action="store_true",
        help="run a space of more trials than MAX_TRIALS (training.experiments.sweep.space)",
    )
    sw.add_argument("--limit", type=options.positive_int, help="run at most this many trials now")
    options.add_quiet(sw, help="no progress bar and no summary")
    sw.set_defaults(func=sweep)


def sweep(args: argparse.Namespace) -> None:
    """Run the sweep; Ctrl-C stops it, keeping every finished trial for ``--resume``."""
    from training.experiments.sweep.run import RESULTS, run_sweep

    try:
        run_sweep(
            args.space,
            args.out,
            resume=args.resume,
            backend=args.backend,
            address=args.address,
            workers=args.workers,
            limit=args.limit,
            quiet=args.quiet,
            force=args.force,
        )
    except KeyboardInterrupt:
        print(
            f"\nmrcap sweep: interrupted; finished trials are in {args.out}/{RESULTS}: "
            f"rerun with --resume",
            file=sys.stderr,
        )
        raise SystemExit(130) from None
