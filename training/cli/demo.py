"""`mrcap demo`: the expert on the default scenario, with its metrics, a plot and a GIF."""

from __future__ import annotations

import argparse
from pathlib import Path

from training.cli import options
from training.cli.evaluate import evaluate


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `demo` to the `mrcap` parser."""
    p = sub.add_parser("demo", help="run the expert on the default scenario, write results")
    p.add_argument("--scenario", default="exp1", help="preset name [exp1]")
    options.add_mode(p)
    p.add_argument("--seed", type=options.seed_value, default=0, help="seed of the episode [0]")
    p.add_argument(
        "--out", type=options.output_dir, default="results", help="output folder [results]"
    )
    p.set_defaults(func=demo)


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
        set=None,
        json=str(out / "demo.json"),
        png=str(out / "demo.png"),
        gif=str(out / "demo.gif"),
    )
    evaluate(ns)
