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

A folder holds a run once it has a checkpoint (`latest.json`) or a result: a `config.json`
alone is what a run that failed before its first checkpoint leaves (bad demonstrations, a
hyperparameter the learner refuses), and a rerun into that folder starts afresh. Every file is
written atomically, and a checkpoint folder is complete before `latest.json`
points at it, so an interrupted run leaves the previous checkpoint loadable and `--resume`
continues from it. The two newest checkpoint folders are kept (and the final one).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from mrcap_env.errors import UsageError
from mrcap_env.scenario.config import Scenario
from training.common.atomic import atomic_write
from training.common.jsonio import read_json, write_json
from training.common.scenarios import scenario_from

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
    return scenario_from(config["scenario"], overrides)


class RunFolder:
    """Paths and atomic writes of one run folder."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.checkpoints = self.path / "checkpoints"

    # Config ---------------------------------------------------------------------------------

    def exists(self) -> bool:
        """Whether the folder holds a run that trained: a checkpoint or a result."""
        return (self.path / CONFIG).exists() and (
            (self.checkpoints / LATEST).exists() or (self.path / RESULT).exists()
        )

    def read_config(self) -> dict[str, Any]:
        config = read_json(self.path / CONFIG, "run config")
        if not isinstance(config, dict):
            raise UsageError(f"{self.path / CONFIG}: the run config is not a JSON object")
        return config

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
        info = read_json(pointer, "checkpoint pointer")
        if not isinstance(info, dict) or not isinstance(info.get("folder"), str):
            raise UsageError(f"{pointer}: the checkpoint pointer has no 'folder'")
        return self.checkpoints / info["folder"], info

    def final_checkpoint(self) -> Path | None:
        result = self.path / RESULT
        if not result.exists():
            return None
        info = read_json(result, "run result")
        if not isinstance(info, dict) or not isinstance(info.get("checkpoint"), str):
            raise UsageError(f"{result}: the run result has no 'checkpoint'")
        return self.path / info["checkpoint"]

    # Evaluations and result -----------------------------------------------------------------

    def read_evaluations(self) -> list[dict[str, Any]]:
        path = self.path / EVALUATIONS
        return read_json(path, "evaluations") if path.exists() else []

    def write_evaluations(self, records: list[dict[str, Any]]) -> None:
        write_json(self.path / EVALUATIONS, records)

    def write_result(self, result: dict[str, Any]) -> None:
        write_json(self.path / RESULT, result)

    def text(self, name: str, content: str) -> None:
        with atomic_write(self.path / name, "w") as f:
            f.write(content)
