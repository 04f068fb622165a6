"""YAML and JSON text read into plain data, bounded in size and depth, duplicate keys refused.

`parse_text` is the scenario reader's entry; `load_yaml` and `load_json` are shared with the
sweep's space files. `Loader` reads YAML 1.2 exponent floats (`1e-3`), `Dumper` quotes text
that `Loader` would read as a number, so a written file reads back the same.
"""

from __future__ import annotations

import json
import re
import typing
from typing import Any

import yaml

from mrcap_env.errors import UsageError
from mrcap_env.scenario.coerce import ScenarioFileError

MAX_DOCUMENT_NODES = 1_000_000
"""Largest file a reader expands [values], aliases counted at every use: a few lines of YAML
anchors can stand for billions of values."""
MAX_DOCUMENT_DEPTH = 64
"""Deepest nesting of lists and mappings a file may have."""
MAX_INTEGER_DIGITS = 20
"""Most digits of an integer in a file or a `--set`/`--hp` value: every integer field is
bounded far below (a seed is below 2**63, 19 digits), and Python refuses to read one of more
than 4300 digits with a message that names neither field nor file."""
_INT_TAG = "tag:yaml.org,2002:int"


def check_integer(text: str, origin: str) -> None:
    """Refuse the integer `text` if it has more than `MAX_INTEGER_DIGITS` digits.

    Raises:
        UsageError: Naming `origin` and the limit.
    """
    digits = sum(char.isalnum() for char in text)
    if digits > MAX_INTEGER_DIGITS:
        raise UsageError(f"{origin}: an integer of {digits} digits ({text[:12]}...); at most "
                         f"{MAX_INTEGER_DIGITS} (MAX_INTEGER_DIGITS)")  # fmt: skip


def check_document(root: yaml.Node, origin: str) -> None:
    """Refuse a composed YAML document that expands beyond `MAX_DOCUMENT_NODES` values, nests
    deeper than `MAX_DOCUMENT_DEPTH` or holds an alias to itself; before anything is built.

    Raises:
        UsageError: Naming `origin` and the limit.
    """
    sizes: dict[int, tuple[int, int]] = {}
    open_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        children = _children(node)
        if done:
            open_nodes.discard(key)
            inner = [sizes[id(c)] for c in children]
            size = 1 + sum(n for n, _ in inner)
            depth = 1 + max((d for _, d in inner), default=0)
            if size > MAX_DOCUMENT_NODES:
                raise UsageError(f"{origin}: expands to more than {MAX_DOCUMENT_NODES:,} values "
                                 "(aliases counted at every use; MAX_DOCUMENT_NODES)")  # fmt: skip
            if depth > MAX_DOCUMENT_DEPTH:
                raise UsageError(f"{origin}: nested deeper than {MAX_DOCUMENT_DEPTH} levels "
                                 "(MAX_DOCUMENT_DEPTH)")  # fmt: skip
            sizes[key] = (size, depth)
            continue
        if key in sizes:
            continue
        if isinstance(node, yaml.ScalarNode) and node.tag == _INT_TAG:
            check_integer(node.value, f"{origin}, line {node.start_mark.line + 1}")
        if key in open_nodes:
            raise UsageError(f"{origin}: an alias refers to a list or mapping that holds it")
        open_nodes.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    return []


def load_yaml(text: str, origin: str, loader: type[yaml.SafeLoader]) -> Any:
    """YAML `text` read with `loader` (a SafeLoader), its size checked first (`check_document`).

    Raises:
        UsageError: The document is too large or too deep; `yaml.YAMLError`: it is not YAML.
    """
    reader = loader(text)
    try:
        try:
            root = reader.get_single_node()
        except RecursionError:
            raise UsageError(f"{origin}: nested too deeply to read") from None
        if root is None:
            return None
        check_document(root, origin)
        return reader.construct_document(root)
    finally:
        reader.dispose()


def load_json(text: str, origin: str, **kwargs: Any) -> Any:
    """JSON `text` (`json.loads` with `kwargs`), nesting bounded by `MAX_DOCUMENT_DEPTH`,
    integers by `MAX_INTEGER_DIGITS`.

    Raises:
        UsageError: Nested too deeply, or too long an integer; `json.JSONDecodeError`: not JSON.
    """
    depth = deepest = 0
    quoted = escaped = False
    for char in text:  # brackets outside strings; cheaper than a parse that recurses
        if quoted:
            escaped, quoted = (False, True) if escaped else (char == "\\", char != '"')
        elif char == '"':
            quoted = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    if deepest > MAX_DOCUMENT_DEPTH:
        raise UsageError(f"{origin}: nested deeper than {MAX_DOCUMENT_DEPTH} levels "
                         "(MAX_DOCUMENT_DEPTH)")  # fmt: skip

    def parse_int(digits: str) -> int:
        check_integer(digits, origin)
        return int(digits)

    return json.loads(text, **{"parse_int": parse_int, **kwargs})


def json_or_text(text: str, origin: str) -> Any:
    """A command-line value: JSON if it parses (bounded as `load_json`), else the text itself.

    Raises:
        UsageError: Naming `origin`: nested too deeply or too long an integer.
    """
    try:
        return load_json(text, origin)
    except json.JSONDecodeError:
        return text
    except RecursionError:
        raise UsageError(f"{origin}: nested too deeply to read") from None


def parse_text(text: str, origin: str, as_json: bool) -> Any:
    if as_json:
        try:
            return load_json(text, origin, object_pairs_hook=_unique_pairs)
        except UsageError:
            raise
        except json.JSONDecodeError as error:
            raise ScenarioFileError(f"{origin}: not valid JSON at line {error.lineno}, column "
                                    f"{error.colno}: {error.msg}") from None  # fmt: skip
        except ValueError as error:
            raise ScenarioFileError(f"{origin}: not valid JSON: {error}") from None
    try:
        return load_yaml(text, origin, Loader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = error.problem or error.context or "cannot parse"
        raise ScenarioFileError(f"{origin}: not valid YAML{where}: {problem}") from None
    except yaml.YAMLError as error:
        raise ScenarioFileError(f"{origin}: not valid YAML: {' '.join(str(error).split())}"
                                ) from None  # fmt: skip


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    for key in keys:
        if keys.count(key) > 1:
            raise ValueError(f"duplicate key {key!r}")
    return dict(pairs)


# YAML 1.2 reads 1e-3 as a number; PyYAML's YAML 1.1 resolver reads it as text.
_FLOAT = re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$""")


class Loader(yaml.SafeLoader):
    """A SafeLoader that reads YAML 1.2 exponent floats and refuses duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, typing.Hashable) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            if isinstance(key, typing.Hashable):
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


class Dumper(yaml.SafeDumper):
    """A SafeDumper that quotes text `Loader` would read as a number."""


for _cls in (Loader, Dumper):
    _cls.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789"))


__all__ = [
    "MAX_DOCUMENT_DEPTH",
    "MAX_DOCUMENT_NODES",
    "MAX_INTEGER_DIGITS",
    "Dumper",
    "Loader",
    "check_document",
    "check_integer",
    "json_or_text",
    "load_json",
    "load_yaml",
    "parse_text",
]
