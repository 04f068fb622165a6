"""Options shared by several `mrcap` commands, each defined once.

A command adds the options it takes with these functions, passing its own default or help
text where it differs; an option name means the same thing in every command:

| option | meaning | commands |
|---|---|---|
| `--mode` | the expert's robot controller: `paper` or `continuous` | evaluate, demo, simulate, bench table3/hardware, collect, scoreboard |
| `--reference` | the expert's reference path: `corridor` or `straight` | evaluate, simulate, bench table3/hardware |
| `--action-mode` | the env's action mode: `wheels` or `twist` | evaluate, collect, train, scoreboard |
| `--set FIELD=VALUE` | a scenario override | collect, train, scoreboard |
| `--episodes`, `--seed` | episodes `seed .. seed + episodes - 1` | evaluate, collect, scoreboard |
| `--backend`, `--workers`, `--address` | where tasks run (`training.common.backend`) | sweep, scoreboard |
"""  # noqa: E501

from __future__ import annotations

import argparse
import sys
from typing import Any, get_args

from mrcap_env.envs.transport import ACTION_MODES
from policies.expert import Mode, Reference
from training.common.backend import BACKENDS

MODES: tuple[str, ...] = get_args(Mode)
REFERENCES: tuple[str, ...] = tuple(sorted(get_args(Reference)))


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def add_mode(
    parser: argparse.ArgumentParser,
    *,
    default: str | None = "paper",
    help: str = "expert robot controller [paper]",
) -> None:
    parser.add_argument("--mode", choices=MODES, default=default, help=help)


def add_reference(
    parser: argparse.ArgumentParser,
    *,
    default: str | None = "corridor",
    help: str = "expert reference path: grid corridor or the paper's straight line [corridor]",
) -> None:
    parser.add_argument("--reference", choices=REFERENCES, default=default, help=help)


def add_action_mode(
    parser: argparse.ArgumentParser, *, help: str = "env action mode [wheels]"
) -> None:
    parser.add_argument("--action-mode", choices=ACTION_MODES, default="wheels", help=help)


def add_episodes(parser: argparse.ArgumentParser, *, episodes: int, seed: int) -> None:
    """`--episodes N --seed S`: the episodes of seeds S .. S + N - 1."""
    parser.add_argument(
        "--episodes", type=positive_int, default=episodes, help=f"number of episodes [{episodes}]"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=seed,
        help=f"seed of the first episode; episode i uses seed + i [{seed}]",
    )


def add_set_option(parser: argparse.ArgumentParser) -> None:
    """`--set FIELD=VALUE` scenario overrides, read by `hyperparams.scenario_overrides`."""
    parser.add_argument(
        "--set",
        action="append",
        metavar="FIELD=VALUE",
        help="scenario override, JSON value (e.g. n_robots=2, goal=[1,0,0])",
    )


def add_backend(
    parser: argparse.ArgumentParser, *, default: str, workers: int | None, workers_help: str
) -> None:
    """`--backend`, `--workers` and `--address` of `training.common.backend.run_tasks`."""
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default=default,
        help=f"local (this machine: --workers processes) or ray: Ray tasks [{default}]",
    )
    parser.add_argument("--workers", type=positive_int, default=workers, help=workers_help)
    parser.add_argument(
        "--address",
        default=None,
        help="with --backend ray: an existing Ray cluster (default: start a local Ray)",
    )


def add_quiet(parser: argparse.ArgumentParser, *, help: str = "no progress bar") -> None:
    parser.add_argument("--quiet", action="store_true", help=help)


class DeprecatedAlias(argparse.Action):
    """An old spelling of an option: stores into the new option's `dest`, with a warning.

    Give the new spelling as `alias_of`; the alias is hidden from `--help`.
    """

    def __init__(self, option_strings: list[str], dest: str, alias_of: str, **kwargs: Any):
        self.alias_of = alias_of
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        print(
            f"{parser.prog}: warning: {option_string} is deprecated; use {self.alias_of}",
            file=sys.stderr,
        )
        setattr(namespace, self.dest, values)
