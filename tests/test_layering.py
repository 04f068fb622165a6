"""The import contracts in pyproject.toml (`[tool.importlinter]`) hold, and they can break.

Layers: `training` -> `policies` -> `mrcap_env`, nothing imports `training`; only
`mrcap_env.world` imports pymunk and only `mrcap_env.render` imports pygame.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")

pytestmark = pytest.mark.skipif(
    not LINT_IMPORTS.exists(), reason="import-linter is not installed (the dev extra)"
)


def _lint(config: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(cwd)}
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", "--no-logo", str(config)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_packages_keep_their_layers() -> None:
    result = _lint(ROOT / "pyproject.toml", ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def _contracts() -> str:
    """The repository's `[tool.importlinter]` tables, as they stand in pyproject.toml."""
    lines, inside = [], False
    for line in (ROOT / "pyproject.toml").read_text(encoding="utf-8").splitlines():
        if line.startswith("["):
            inside = "tool.importlinter" in line
        if inside:
            lines.append(line)
    assert lines, "pyproject.toml has no [tool.importlinter] section"
    return "\n".join(lines) + "\n"


def _tree(root: Path, files: dict[str, str]) -> None:
    base = {
        "mrcap_env/__init__.py": "",
        "mrcap_env/world/__init__.py": "",
        "mrcap_env/world/physics.py": "import pymunk\n",
        "mrcap_env/render.py": "def draw():\n    import pygame\n",
        "policies/__init__.py": "import mrcap_env\n",
        "training/__init__.py": "import policies\nimport mrcap_env\n",
    }
    for name, text in {**base, **files}.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    (root / "pyproject.toml").write_text(_contracts(), encoding="utf-8")


@pytest.mark.parametrize(
    ("files", "broken"),
    [
        ({}, None),
        ({"mrcap_env/metrics.py": "import policies\n"}, "Layers"),
        ({"policies/expert.py": "from training import cli\n"}, "Layers"),
        ({"mrcap_env/envs.py": "import training\n"}, "Layers"),
        ({"mrcap_env/envs.py": "import pymunk\n"}, "pymunk"),
        ({"policies/expert.py": "import pymunk\n"}, "pymunk"),
        ({"training/plots.py": "import pygame\n"}, "pygame"),
    ],
)
def test_the_contracts_catch_a_wrong_import(
    tmp_path: Path, files: dict[str, str], broken: str | None
) -> None:
    _tree(tmp_path, files)
    result = _lint(tmp_path / "pyproject.toml", tmp_path)
    if broken is None:
        assert result.returncode == 0, result.stdout + result.stderr
        return
    assert result.returncode != 0, result.stdout
    lines = [line for line in result.stdout.splitlines() if " BROKEN" in line]
    assert len(lines) == 1 and broken in lines[0], result.stdout
