"""The command reference of docs/cli.md, rendered from the `mrcap` parser itself.

Each command (and subcommand) gets its usage line and a table of its arguments: the option
strings, the value it takes (its choices, or its metavar) and its help text, which states the
default. `docs_tables` renders it into the ``<!-- table:cli -->`` block, so ``make docs``
rewrites it and the docs test fails when a command's options and the page differ.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator

from training.cli.main import DESCRIPTION, build_parser


def subcommands(
    parser: argparse.ArgumentParser,
) -> Iterator[tuple[str, str, list[str], argparse.ArgumentParser]]:
    """(name, help, aliases, parser) of each subcommand of `parser`, in the order of `--help`."""
    for action in parser._actions:
        if not isinstance(action, argparse._SubParsersAction):
            continue
        for choice in action._choices_actions:
            sub = action.choices[choice.dest]
            aliases = [n for n, p in action.choices.items() if p is sub and n != choice.dest]
            yield choice.dest, choice.help or "", aliases, sub


def _value(action: argparse.Action) -> str:
    """The value an argument takes: its choices, its metavar, or nothing for a flag."""
    if action.nargs == 0:
        return ""
    if action.choices is not None:
        return ", ".join(f"`{c}`" for c in action.choices)
    metavar = action.metavar or (action.dest if not action.option_strings else action.dest.upper())
    suffix = {"+": " ...", "*": " ...", "?": " (optional)"}.get(str(action.nargs), "")
    return f"`{metavar}`{suffix}"


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _usage(path: str, parser: argparse.ArgumentParser) -> str:
    """`mrcap CMD [options] POSITIONAL ...`, with the required options spelled out."""
    words = [path]
    optional = [a for a in _arguments(parser) if a.option_strings]
    required = [a for a in optional if a.required]
    if len(optional) > len(required):
        words.append("[options]")
    for action in required:
        words.append(f"{action.option_strings[-1]} {action.metavar or action.dest.upper()}")
    for action in _arguments(parser):
        if not action.option_strings:
            name = action.metavar or action.dest
            words.append({"?": f"[{name}]", "+": f"{name} [{name} ...]",
                          "*": f"[{name} ...]"}.get(str(action.nargs), name))  # fmt: skip
    if any(isinstance(a, argparse._SubParsersAction) for a in parser._actions):
        words.append("COMMAND")
    return " ".join(words)


def _arguments(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The documented arguments of `parser`: not `--help`, not suppressed, not subcommands."""
    return [
        a
        for a in parser._actions
        if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))
        and a.help != argparse.SUPPRESS
    ]


def _section(path: str, help_: str, parser: argparse.ArgumentParser, level: int) -> list[str]:
    lines = [f"{'#' * level} `{path}`", ""]
    if help_:
        lines += [_cell(help_[0].upper() + help_[1:]) + ".", ""]
    lines += ["```text", _usage(path, parser), "```", ""]
    arguments = _arguments(parser)
    if arguments:
        lines += ["| argument | value | meaning |", "|---|---|---|"]
        for action in arguments:
            if action.option_strings:
                names, value = ", ".join(f"`{s}`" for s in action.option_strings), _value(action)
            else:  # a positional: its name, and its choices if it has any
                names = f"`{_cell(action.metavar or action.dest)}`"
                value = _value(action) if action.choices is not None else ""
            lines.append(f"| {names} | {value} | {_cell(action.help or '')} |")
        lines.append("")
    for name, sub_help, aliases, sub in subcommands(parser):
        also = f" (also `{'`, `'.join(aliases)}`)" if aliases else ""
        section = _section(f"{path} {name}", sub_help, sub, level + 1)
        section[0] += also
        lines += section
    return lines


def render_cli(parser: argparse.ArgumentParser | None = None) -> str:
    """The reference of every `mrcap` command as Markdown, one section per (sub)command."""
    parser = parser or build_parser()
    lines = _section("mrcap", "", parser, 3)
    lines[2:2] = [DESCRIPTION, ""]
    return "\n".join(lines).rstrip("\n")
