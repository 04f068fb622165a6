"""Options shared by several `mrcap` commands, each defined once.

A command adds the options it takes with these functions, passing its own default or help
text where it differs; an option name means the same thing in every command:

| option | meaning | commands |
|---|---|---|
| `--mode` | the expert's robot controller: `paper` or `continuous` | evaluate, demo, simulate, bench table3/hardware, collect, scoreboard |
| `--reference` | the expert's reference path: `corridor`, `straight`, `sine` or `circle` | evaluate, simulate, bench table3/hardware |
| `--action-mode` | the env's action mode: `wheels` or `twist` | evaluate, collect, train, scoreboard |
| `--scenario` | a preset name or a scenario file | evaluate, simulate (FILE), collect, train, scoreboard |
| `--set FIELD=VALUE` | a scenario override, checked against the field | evaluate, collect, train, scoreboard |
| `--episodes`, `--seed` | episodes `seed .. seed + episodes - 1`; seeds are >= 0 | evaluate, collect, scoreboard |
| `--backend`, `--workers`, `--address` | where tasks run (`training.common.backend`) | sweep, scoreboard |
| `--out`, `--json`, `--png`, `--gif` | an output folder or file, checked before work starts | every command that writes |

Every value is checked here, by the argparse type of its option, before a command starts: a
bad one ends the command with one line and exit status 2 (`Parser.error`). An output file
(`output_file`) must be a regular file or not exist yet (a link, FIFO, device or folder there
is refused; the atomic writer checks again when it writes), and the output files of one
command must be different files (`distinct_outputs`).
"""  # noqa: E501

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, get_args

from mrcap_env.envs.transport import ACTION_MODES
from mrcap_env.errors import UsageError
from mrcap_env.scenario.documents import json_or_text
from policies.expert import Mode, Reference
from training.common.atomic import regular_target
from training.common.backend import BACKENDS

MODES: tuple[str, ...] = get_args(Mode)
REFERENCES: tuple[str, ...] = tuple(sorted(get_args(Reference)))


MAX_EPISODES = 1_000_000
"""Most episodes of one command (`--episodes`): each episode's seed and record are held in
memory (a few hundred bytes each), and at 0.1 s or more per episode this is over a day;
`--episodes 10**10` listed 80 GB of seeds before its first episode."""
MAX_WORKERS = 1024
"""Most worker processes, Ray tasks at once or torch threads (`--workers`, `--processes`,
`--threads`): each local worker is a Python process of 100 MiB or more, started at once."""

TEMP_NAME_EXTRA = 18
"""Characters the temporary sibling of an atomic write adds to a file name
(`training.common.atomic`: ``.{stem}.{12 hex}.tmp{suffix}``)."""


class Parser(argparse.ArgumentParser):
    """An `ArgumentParser` whose errors are one line (no usage block), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def one_line(message: object) -> str:
    """`message` as one line: its lines joined with "; ", surrounding space removed."""
    lines = [line.strip() for line in str(message).strip().splitlines()]
    return "; ".join(line for line in lines if line) or type(message).__name__


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def bounded_int(limit: int, name: str) -> Callable[[str], int]:
    """An argparse type: an integer in [1, `limit`] (`name`: the limit's constant)."""

    def parse(text: str) -> int:
        value = positive_int(text)
        if value > limit:
            raise argparse.ArgumentTypeError(f"must be <= {limit:,} ({name}), got {value}")
        return value

    return parse


def nonnegative_int(text: str) -> int:
    """An argparse type: an integer >= 0."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _finite_float(text: str, zero_allowed: bool) -> float:
    """A finite number > 0 (or >= 0 with `zero_allowed`), else argparse's one-line error."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and (value >= 0 if zero_allowed else value > 0)):
        bound = ">= 0" if zero_allowed else "> 0"
        raise argparse.ArgumentTypeError(f"must be finite and {bound}, got {text}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    return _finite_float(text, zero_allowed=False)


def spec_list(text: str) -> list[str]:
    """An argparse type: comma-separated policy specs, none empty, none twice."""
    specs = [part.strip() for part in text.split(",")]
    if not any(specs):
        raise argparse.ArgumentTypeError("expected comma-separated policy specs, got none")
    if "" in specs:
        raise argparse.ArgumentTypeError(f"{text!r}: an empty spec between commas")
    twice = sorted({s for s in specs if specs.count(s) > 1})
    if twice:
        raise argparse.ArgumentTypeError(f"{text!r}: {twice[0]!r} is given twice")
    return specs


def nonnegative_float(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    return _finite_float(text, zero_allowed=True)


class LowHigh(argparse.Action):
    """`nargs="+"` of one value or a LOW HIGH range (LOW <= HIGH); a third value is refused."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        if len(values) > 2 or values[0] > values[-1]:
            parser.error(f"argument {option_string}: expected one value or LOW HIGH with "
                         f"LOW <= HIGH, got {' '.join(map(str, values))}")  # fmt: skip
        setattr(namespace, self.dest, list(values))


def unit_interval(text: str) -> float:
    """An argparse type: a number in [0, 1)."""
    value = nonnegative_float(text)
    if value >= 1:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {text}")
    return value


def seed_value(text: str) -> int:
    """An argparse type: a seed, an integer in [0, 2**63) (NumPy refuses negative seeds)."""
    value = _integer(text)
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**63), got {value}")
    return value


def _path_text(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a path, got an empty string")
    if "\0" in text:
        raise argparse.ArgumentTypeError(f"{text!r}: a path cannot hold a NUL character")
    return Path(text)


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # a name too long, or a loop of links
        return False


def _name_max(folder: Path) -> int:
    """The longest file name [bytes] of the file system that holds (or would hold) `folder`."""
    while not _exists(folder) and folder != folder.parent:
        folder = folder.parent
    try:
        return os.pathconf(folder if _exists(folder) else ".", "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return 255


def _check_names(path: Path) -> None:
    """Each part of `path` must fit the file system, and no existing parent be a file."""
    limit = _name_max(path.parent)
    for part in path.parts:
        if len(os.fsencode(part)) > limit:
            raise argparse.ArgumentTypeError(f"{path}: the name {part[:20]!r}... is longer than "
                                             f"the file system's {limit} bytes")  # fmt: skip
    for parent in path.parents:
        if _exists(parent):
            if not parent.is_dir():
                raise argparse.ArgumentTypeError(f"{path}: {parent} is a file, not a folder")
            break


def output_file(text: str) -> str:
    """An argparse type: a file to write (atomically): not a folder, its name short enough for
    the temporary sibling, no parent that is a file, nothing but a regular file there now."""
    path = _path_text(text)
    _check_names(path)
    if (path.is_dir() and not path.is_symlink()) or text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(f"{text}: is a folder; give a file name")
    try:
        regular_target(path)
    except UsageError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    if len(os.fsencode(path.name)) + TEMP_NAME_EXTRA > _name_max(path.parent):
        raise argparse.ArgumentTypeError(
            f"{text}: the file name is too long to write atomically "
            f"(at most {_name_max(path.parent) - TEMP_NAME_EXTRA} bytes)"
        )
    return text


def distinct_outputs(args: argparse.Namespace, *names: str) -> None:
    """The output files given for the options `names` (argparse dests) must be different
    files: two options naming one file (after resolving links and `..`) would overwrite
    each other.

    Raises:
        UsageError: Two options name the same file.
    """
    seen: dict[Path, str] = {}
    for name in names:
        value = getattr(args, name, None)
        if not value:
            continue
        key = Path(value).resolve()
        option = "--" + name.replace("_", "-")
        if key in seen:
            raise UsageError(f"{seen[key]} and {option} name the same file {value}; "
                             "give each output its own file")  # fmt: skip
        seen[key] = option


def output_dir(text: str) -> str:
    """An argparse type: a folder to write into: not an existing file, no parent that is a
    file, and names short enough for the atomic writes inside it."""
    path = _path_text(text)
    _check_names(path / "x")
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, not a folder")
    return text


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """`--set FIELD=VALUE` items as scenario overrides (values are JSON, else text).

    Raises:
        UsageError: An item without ``=`` or without a field name.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set {item!r}: expected FIELD=VALUE (e.g. n_robots=2)")
        out[key.strip()] = json_or_text(text, f"--set {key.strip()}")
    return out


def scenario_with_overrides(spec: str, overrides: dict[str, Any], checks: str | None = None) -> Any:
    """The scenario of `spec` (a preset name or a scenario file) with `--set` overrides.

    `checks` overrides the scenario's own `checks` (``"kinematic"`` for the kinematic world).

    Each override is tried alone first, so a value of the wrong type or out of range is
    reported with its field: ``--set goal=5: goal: expected 3 numbers``.

    Raises:
        UsageError: An unknown preset or field, or a value the field refuses.
    """
    from mrcap_env.scenario.config import with_overrides
    from training.common.scenarios import read_scenario

    base = read_scenario(spec, checks)
    for key, value in overrides.items():
        try:
            with_overrides(base, **{key: value})
        except UsageError:
            raise
        except (TypeError, ValueError) as error:
            raise UsageError(f"--set {key}={json.dumps(value)}: {one_line(error)}") from None
    try:
        return with_overrides(base, **overrides)
    except UsageError:
        raise
    except (TypeError, ValueError) as error:
        raise UsageError(f"--set: {one_line(error)}") from None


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
    help: str = (
        "expert reference path: grid corridor, the paper's straight line, or the authors' "
        "sine / circle shapes [corridor]"
    ),
) -> None:
    parser.add_argument("--reference", choices=REFERENCES, default=default, help=help)


def add_action_mode(
    parser: argparse.ArgumentParser, *, help: str = "env action mode [wheels]"
) -> None:
    parser.add_argument("--action-mode", choices=ACTION_MODES, default="wheels", help=help)


def add_episodes(parser: argparse.ArgumentParser, *, episodes: int, seed: int) -> None:
    """`--episodes N --seed S`: the episodes of seeds S .. S + N - 1."""
    parser.add_argument(
        "--episodes",
        type=bounded_int(MAX_EPISODES, "MAX_EPISODES"),
        default=episodes,
        help=f"number of episodes [{episodes}]",
    )
    parser.add_argument(
        "--seed",
        type=seed_value,
        default=seed,
        help=f"seed of the first episode; episode i uses seed + i [{seed}]",
    )


def add_set_option(parser: argparse.ArgumentParser) -> None:
    """`--set FIELD=VALUE` scenario overrides, read by `parse_set`."""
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
    parser.add_argument(
        "--workers", type=bounded_int(MAX_WORKERS, "MAX_WORKERS"), default=workers,
        help=workers_help,
    )  # fmt: skip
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
