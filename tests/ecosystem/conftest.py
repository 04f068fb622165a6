"""Fixtures of the ecosystem tests: each third-party tool used as its own docs say."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from mrcap_env import RobotFailure

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "ecosystem.md"


def _doc_blocks(heading: str, language: str) -> list[str]:
    """The fenced `language` blocks of the `## heading` section of docs/ecosystem.md."""
    text = DOCS.read_text(encoding="utf-8")
    section = text.split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(rf"```{language}\n(.*?)```", section, flags=re.S)


def _run_block(block: str, language: str, cwd: Path, **env: str) -> subprocess.CompletedProcess:
    """Run a docs block as a reader would paste it: `bash` or `python`, the venv first on
    PATH (its `python` and `mrcap`), this checkout importable; fails on a non-zero exit."""
    path = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
    full = {**os.environ, "PATH": path, "PYTHONPATH": str(ROOT), **env}
    command = ["bash", "-e", "-c", block] if language == "bash" else [sys.executable, "-c", block]
    done = subprocess.run(command, capture_output=True, text=True, env=full, cwd=cwd, timeout=600)
    assert done.returncode == 0, (block, done.stdout[-2000:], done.stderr[-3000:])
    return done


@pytest.fixture
def doc_blocks():
    """`doc_blocks(heading, language)`: the fenced blocks of a section of docs/ecosystem.md."""
    return _doc_blocks


@pytest.fixture
def run_block():
    """`run_block(block, language, cwd, **env)`: run a docs block as pasted into a shell."""
    return _run_block


@pytest.fixture
def early_failure() -> dict:
    """Overrides of `hw-failure` that move its robot failure from 40 s to 1 s (10 steps), so
    that short rollouts see robot 3 leave."""
    return {"events": (RobotFailure(time=1.0, robot=3, mode="detach"),)}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every test of this folder `ecosystem` (they need the ecosystem extra)."""
    here = Path(__file__).parent
    for item in items:
        if item.path.is_relative_to(here):
            item.add_marker(pytest.mark.ecosystem)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Small networks on a shared machine: one thread is the fastest."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
