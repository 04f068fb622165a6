"""Values of a parsed scenario file checked against the config dataclasses' type hints.

Every check raises `ScenarioFileError` naming the field as the file names it
(`robots.count: expected an integer, got 'four'`).
"""

from __future__ import annotations

import numbers
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal

from mrcap_env.errors import UsageError, did_you_mean


class ScenarioFileError(UsageError):
    """A scenario file that cannot be read or is invalid; the one-line message names the field."""


def coerce(value: Any, hint: Any, where: str) -> Any:
    """`value` checked against the type annotation `hint` of a config field."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return coerce(value, inner, where)
    if origin is Literal:
        if value not in args:
            raise expected(where, "one of " + ", ".join(map(repr, args)), value)
        return value
    if origin is tuple:
        if not is_list(value) or len(value) != len(args):
            raise expected(where, f"a list of {len(args)} values", value)
        return tuple(coerce(v, a, f"{where}[{i}]")
                     for i, (v, a) in enumerate(zip(value, args, strict=True)))  # fmt: skip
    if hint is float:
        return number(value, where)
    if hint is int:
        return integer(value, where)
    if hint is str:
        if not isinstance(value, str):
            raise expected(where, "text", value)
        return value
    raise TypeError(f"{where}: no file form for the type {hint!r}")


def is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def number(value: Any, where: str) -> float:
    if not is_number(value):
        raise expected(where, "a number", value)
    return float(value)


def integer(value: Any, where: str) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise expected(where, "an integer", value)
    return int(value)


def is_list(value: Any) -> bool:
    return isinstance(value, list | tuple)


def expected(where: str, kind: str, value: Any) -> ScenarioFileError:
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return ScenarioFileError(f"{where}: expected {kind}, got {text}")


def tuples(value: Any) -> Any:
    """Lists as tuples, recursively (a planner's σ triples are tuples)."""
    return tuple(tuples(v) for v in value) if isinstance(value, list) else value


def items(value: Any, where: str, keys: tuple[str, ...]) -> list[tuple[str, dict[str, Any]]]:
    """A mapping or a list of mappings, each with its name in error messages."""
    if value is None:
        return []
    if isinstance(value, Mapping):
        return [(where, mapping(value, where, keys))]
    if not is_list(value):
        raise expected(where, "a mapping or a list of mappings", value)
    return [(f"{where}[{i}]", mapping(v, f"{where}[{i}]", keys)) for i, v in enumerate(value)]


def mapping(value: Any, where: str, known: tuple[str, ...] | list[str]) -> dict[str, Any]:
    """`value` as a dict, refusing keys not in `known` with the closest one suggested."""
    if not isinstance(value, Mapping):
        if not where:
            raise expected("the top level", "a mapping of scenario keys", value)
        raise expected(where, "a mapping of keys", value)
    for key in value:
        if key not in known:
            hint = did_you_mean(key, known)
            raise ScenarioFileError(f"{where + '.' if where else ''}{key}: unknown key{hint}")
    return dict(value)


__all__ = [
    "ScenarioFileError",
    "coerce",
    "expected",
    "integer",
    "is_list",
    "is_number",
    "items",
    "mapping",
    "number",
    "tuples",
]
