"""The `mrcap` command line: one module of `training.cli` per command.

Each module in `COMMANDS` defines `add_parser(subparsers)`, which adds its subcommand and sets
``func`` to the handler. A user error (`USER_ERRORS`: an invalid value, name or file the user
gave) ends the command with a one-line message and exit status 2, as argparse's own errors do;
any other exception is a programming error and raises with its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from mrcap_env.errors import UsageError

COMMANDS = (
    "training.cli.evaluate",
    "training.cli.demo",
    "training.cli.bench",
    "training.cli.simulate",
    "training.cli.scenario",
    "training.cli.sweep",
    "training.cli.collect",
    "training.cli.train",
    "training.cli.scoreboard",
    "training.cli.view",
)
"""Modules that define `add_parser(subparsers)`, in the order of `mrcap --help`."""

DESCRIPTION = (
    "MR.CAP Gym: evaluate policies, simulate scenario files, reproduce the paper's tables, "
    "sweep parameters, collect demonstrations, train and score learned agents."
)

USER_ERRORS: tuple[type[Exception], ...] = (UsageError, ValueError, FileNotFoundError)
"""What a user can fix: `UsageError` (`ScenarioFileError`, `SpaceError`, ...), the `ValueError`
that every config and argument validation raises, and a file the user named that is missing."""


def build_parser() -> argparse.ArgumentParser:
    """The `mrcap` parser with every command of `COMMANDS`."""
    parser = argparse.ArgumentParser(prog="mrcap", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show tracebacks of user errors too")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run `mrcap` with `argv` (default: the command line); the exit status."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except USER_ERRORS as error:
        if args.debug:
            raise
        print(f"mrcap: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
