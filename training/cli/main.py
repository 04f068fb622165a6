"""The `mrcap` command line: one module of `training.cli` per command.

Each module in `COMMANDS` defines `add_parser(subparsers)`, which adds its subcommand and sets
``func`` to the handler. A user error (`USER_ERRORS`: an invalid value, name or file the user
gave, or a file system refusal of a path the user gave) ends the command with a one-line
message and exit status 2, as argparse's own errors do (`options.Parser` keeps those to one line
too). Ctrl-C (or SIGTERM) ends it with "interrupted" and exit status 130, after the command's own
cleanup has run; a Ray started by the command is shut down on every exit path Python sees. Any
other exception is a programming error and raises with its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pickle
import signal
import sys
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager

from mrcap_env.errors import UsageError
from training.cli.options import Parser, one_line
from training.common.backend import shutdown_ray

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

USER_ERRORS: tuple[type[Exception], ...] = (UsageError, ValueError, OSError)
"""What a user can fix: `UsageError` (`ScenarioFileError`, `SpaceError`, ...), the `ValueError`
that every config and argument validation raises, and an `OSError` of the file system (a file the
user named that is missing, a folder where a file is wanted, a name too long, no permission, a
full disk)."""

UNREADABLE_FILES: tuple[type[Exception], ...] = (
    pickle.UnpicklingError,
    zipfile.BadZipFile,
    EOFError,
    RuntimeError,
)
"""What the pickle, zip and torch readers raise on a damaged file (a checkpoint, a dataset);
a `RuntimeError` only when its message says so (`_unreadable`)."""

INTERRUPTED = 130
"""Exit status after Ctrl-C or SIGTERM (128 + SIGINT, the shell's convention)."""


def build_parser() -> argparse.ArgumentParser:
    """The `mrcap` parser with every command of `COMMANDS`."""
    parser = Parser(prog="mrcap", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show tracebacks of user errors too")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run `mrcap` with `argv` (default: the command line); the exit status."""
    args = build_parser().parse_args(argv)
    try:
        with _terminate_as_interrupt():
            args.func(args)
    except USER_ERRORS as error:
        if args.debug:
            raise
        print(f"mrcap: error: {one_line(error)}", file=sys.stderr)
        return 2
    except UNREADABLE_FILES as error:
        if args.debug or not _unreadable(error):
            raise
        print(f"mrcap: error: a file could not be read (corrupted or truncated?): "
              f"{type(error).__name__}: {one_line(error)}", file=sys.stderr)  # fmt: skip
        return 2
    except MemoryError:
        if args.debug:
            raise
        print(f"mrcap: error: out of memory in mrcap {args.command}; ask for a smaller "
              "team, horizon, world or dataset", file=sys.stderr)  # fmt: skip
        return 2
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"\nmrcap {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except SystemExit as exit_:  # a command that printed its own message
        return exit_.code if isinstance(exit_.code, int) else 1
    finally:
        shutdown_ray()
    return 0


@contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """Inside the block, SIGTERM raises `KeyboardInterrupt` (as Ctrl-C does), so `finally`
    blocks, atomic writes and the Ray shutdown run; outside the main thread it does nothing."""
    try:
        previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _unreadable(error: Exception) -> bool:
    if not isinstance(error, RuntimeError):
        return True
    text = str(error)
    return "PytorchStreamReader" in text or "corrupt" in text.lower()


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
