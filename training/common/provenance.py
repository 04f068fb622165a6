"""Where a dataset or a run came from: package versions, the git commit, the command line."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from mrcap_env.scenario.config import Scenario
from training.common.jsonio import plain

PACKAGES = (
    "mrcap-gym",
    "gymnasium",
    "pettingzoo",
    "pymunk",
    "gtsam",
    "stable_baselines3",
    "torch",
    "safetensors",
    "numpy",
)
_REPO = Path(__file__).resolve().parents[2]


def versions() -> dict[str, str | None]:
    """Python and the installed version of every package a result depends on (None: absent)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit() -> dict[str, Any]:
    """The checkout's commit and whether tracked files differ from it (None outside git)."""

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", *args], cwd=_REPO, capture_output=True, text=True, timeout=10, check=True
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip()

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def scenario_config(scenario: Scenario) -> dict[str, Any]:
    """The scenario as plain JSON data (nested dataclasses become dicts, tuples lists)."""
    return plain(dataclasses.asdict(scenario))


def provenance() -> dict[str, Any]:
    """Versions, git state, command line and a UTC time stamp."""
    return {
        "versions": versions(),
        "git": git_commit(),
        "argv": list(sys.argv),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "platform": platform.platform(),
    }
