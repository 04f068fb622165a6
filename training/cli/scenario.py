"""`mrcap scenario`: write a preset as a scenario file, and check scenario files."""

from __future__ import annotations

import argparse
import json

import numpy as np

from mrcap_env.errors import UsageError
from mrcap_env.scenario.files import dump_scenario, scenario_to_dict
from mrcap_env.scenario.presets import PRESETS, InfeasibleLayoutError, sample_layout
from training.common.scenarios import read_scenario


def dump(args: argparse.Namespace) -> None:
    """Print a preset (or a file, normalised) as a scenario file."""
    scenario = read_scenario(args.name)
    if args.json:
        print(json.dumps(scenario_to_dict(scenario, every_field=args.template), indent=2))
    else:
        print(dump_scenario(scenario, template=args.template), end="")


def validate(args: argparse.Namespace) -> None:
    """Check scenario files; print one line per valid file, stop at the first invalid one."""
    for spec in args.files:
        s = read_scenario(spec)
        if s.layout is not None:  # a layout no draw satisfies fails here, not at reset
            try:
                sample_layout(s, np.random.default_rng(0))
            except InfeasibleLayoutError as error:
                raise UsageError(f"{spec}: {error}") from None
        formation = s.formation if isinstance(s.formation, str) else "given formation"
        events = f", {len(s.events)} event(s)" if s.events else ""
        print(f"{spec}: ok ({s.name}: {s.n_robots} robots, {formation}, "
              f"{len(s.obstacles)} obstacles{events})")  # fmt: skip


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `scenario dump` and `scenario validate` to the `mrcap` parser."""
    parser = sub.add_parser("scenario", help="write or check scenario files (YAML or JSON)")
    commands = parser.add_subparsers(dest="scenario_command", required=True)
    du = commands.add_parser("dump", help="print a preset as a scenario file")
    du.add_argument("name", metavar="NAME", help=f"preset ({', '.join(PRESETS)}) or file")
    du.add_argument("--json", action="store_true", help="JSON instead of commented YAML")
    du.add_argument(
        "--template",
        action="store_true",
        help="every field with its value or default, and the left-out sections as comments",
    )
    du.set_defaults(func=dump)
    va = commands.add_parser("validate", help="check scenario files, planner parameters too")
    va.add_argument("files", metavar="FILE", nargs="+", help="scenario file (.yaml/.yml/.json)")
    va.set_defaults(func=validate)
