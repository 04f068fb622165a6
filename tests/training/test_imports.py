"""The import graph of `training`: no cycles, and each layer imports only those below it."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from training.cli.main import COMMANDS

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("mrcap_env", "policies", "training")


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every project module `path` imports, at module level or inside a function."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(n for n in names if n.split(".")[0] in PACKAGES)
    return found


def _graph() -> dict[str, set[str]]:
    files = {_module(p): p for package in PACKAGES for p in (ROOT / package).rglob("*.py")}
    graph = {
        name: {m for m in _imports(path) if m in files} - {name} for name, path in files.items()
    }
    graph["training.cli.main"] |= set(COMMANDS)  # imported by name when the parser is built
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_import_cycles_in_training() -> None:
    graph = _graph()
    training = {k: {m for m in v if m.startswith("training")} for k, v in graph.items()
                if k.startswith("training")}  # fmt: skip
    assert _cycle(training) is None


def test_cycle_finder_finds_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


CLI_READERS = ("training.cli", "training.experiments.docs_cli")
"""Modules that may import `training.cli`: the command line, and the renderer of its reference
page, which reads the parser itself."""


def test_layers() -> None:
    """Only the command line (and its reference's renderer) imports `training.cli`;
    `training.common` imports no other layer; `mrcap_env` and `policies` never import
    `training`."""
    for name, imported in _graph().items():
        if not name.startswith(CLI_READERS):
            assert not {m for m in imported if m.startswith("training.cli")}, name
        if name.startswith("training.common"):
            assert all(m.startswith("training.common") for m in imported if "training" in m), name
        if not name.startswith("training"):
            assert not {m for m in imported if m.startswith("training")}, name


@pytest.mark.parametrize("module", COMMANDS)
def test_every_command_imports_alone(module: str) -> None:
    """Each command module imports in a fresh interpreter (no order-dependent import)."""
    subprocess.run(
        [sys.executable, "-c", f"import {module}; assert callable({module}.add_parser)"],
        check=True,
        cwd=ROOT,
    )
