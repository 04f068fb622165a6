"""A training run's folder: config, checkpoints, evaluations, result.

```
runs/NAME/
  config.json             algorithm, scenario, action mode, seed, budget, hyperparameters,
                          git commit, package versions, command line
  checkpoints/<step>/     one checkpoint per folder (model, normaliser, trainer state)
  checkpoints/latest.json which checkpoint folder is the newest complete one
  evaluations.json        the periodic evaluations on the fixed seed list
  result.json             written last: the final checkpoint, wall time, env steps/s, final eval
  tb/                     TensorBoard logs, only if `tensorboard` is importable
```

Every file is written atomically, and a checkpoint folder is complete before `latest.json`
points at it, so an interrupted run leaves the previous checkpoint loadable and `--resume`
continues from it. The two newest checkpoint folders are kept (and the final one).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.presets import make_scenario
from training.common.atomic import atomic_write
from training.common.jsonio import write_json

CONFIG = "config.json"
RESULT = "result.json"
EVALUATIONS = "evaluations.json"
LATEST = "latest.json"
KEEP = 2


def run_scenario(config: dict[str, Any], *, training: bool = False) -> Scenario:
    """The scenario of a run: its preset with the run's `overrides` (and, for the training
    env of an RL agent, the hyperparameters' `env_kwargs` on top)."""
    overrides = dict(config.get("overrides") or {})
    if training:
        overrides.update(config["hyperparams"].get("env_kwargs") or {})
    return make_scenario(config["scenario"], **overrides)


class RunFolder:
    """Paths and atomic writes of one run folder."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.checkpoints = self.path / "checkpoints"

    # Config ---------------------------------------------------------------------------------

    def exists(self) -> bool:
        return (self.path / CONFIG).exists()

    def read_config(self) -> dict[str, Any]:
        return json.loads((self.path / CONFIG).read_text())

    def write_config(self, config: dict[str, Any]) -> None:
        write_json(self.path / CONFIG, config)

    # Checkpoints ----------------------------------------------------------------------------

    def new_checkpoint(self, step: int) -> Path:
        """An empty folder for the checkpoint at `step` (replacing a stale one)."""
        folder = self.checkpoints / f"{step:012d}"
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        return folder

    def commit_checkpoint(self, folder: Path, step: int, extra: dict | None = None) -> None:
        """Point `latest.json` at a complete checkpoint folder; prune older ones."""
        write_json(
            self.checkpoints / LATEST, {"step": step, "folder": folder.name, **(extra or {})}
        )
        final = self.final_checkpoint()
        keep = {folder.name} | ({final.name} if final else set())
        older = sorted(p for p in self.checkpoints.iterdir() if p.is_dir())
        for stale in [p for p in older if p.name not in keep][: max(0, len(older) - KEEP)]:
            shutil.rmtree(stale, ignore_errors=True)

    def latest_checkpoint(self) -> tuple[Path, dict[str, Any]] | None:
        """(folder, pointer) of the newest complete checkpoint, or None."""
        pointer = self.checkpoints / LATEST
        if not pointer.exists():
            return None
        info = json.loads(pointer.read_text())
        return self.checkpoints / info["folder"], info

    def final_checkpoint(self) -> Path | None:
        result = self.path / RESULT
        if not result.exists():
            return None
        return self.path / json.loads(result.read_text())["checkpoint"]

    # Evaluations and result -----------------------------------------------------------------

    def read_evaluations(self) -> list[dict[str, Any]]:
        path = self.path / EVALUATIONS
        return json.loads(path.read_text()) if path.exists() else []

    def write_evaluations(self, records: list[dict[str, Any]]) -> None:
        write_json(self.path / EVALUATIONS, records)

    def write_result(self, result: dict[str, Any]) -> None:
        write_json(self.path / RESULT, result)

    def text(self, name: str, content: str) -> None:
        with atomic_write(self.path / name, "w") as f:
            f.write(content)
