"""A training run's folder: config, checkpoints, evaluations, result.

```
runs/NAME/
  config.json             algorithm, scenario, action mode, seed, budget, hyperparameters,
                          git commit, package versions, command line
  checkpoints/<step>/     one checkpoint per folder: the policy in safe files
                          (`policies.learned.checkpoint`), the trainer's state for --resume,
                          and manifest.json, the SHA-256 of each, written last
  checkpoints/latest.json which checkpoint folder is the newest complete one
  evaluations.json        the periodic evaluations on the fixed seed list
  result.json             the final checkpoint, wall time, env steps/s, final eval
  manifest.json           written last, once the run is finished: the SHA-256 of every file
                          of the run but tb/ and the lock file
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
from policies.learned.checkpoint import VIEW_KEYS, Checkpoint, policy_files
from policies.learned.loaders import OLD_FORMAT
from policies.learned.manifest import MANIFEST, manifest_bytes
from training.common.atomic import atomic_write
from training.common.jsonio import read_json, write_json
from training.common.scenarios import scenario_from

CONFIG = "config.json"
RESULT = "result.json"
EVALUATIONS = "evaluations.json"
LATEST = "latest.json"
LOCK = ".train.lock"
"""The lock file `mrcap train` holds while it writes the folder (`training.common.folder_lock`)."""
KEEP = 2
VIEW_DEFAULTS = {"frame": "world", "inputs": "all", "goal_scales": [], "obstacle_features": False}
"""What a policy reads (`policies.learned.view.LearnerView`) unless its hyperparameters say."""


def run_scenario(config: dict[str, Any], *, training: bool = False) -> Scenario:
    """The scenario of a run: its preset with the run's `overrides` (and, for the training
    env of an RL agent, the hyperparameters' `env_kwargs` on top)."""
    overrides = dict(config.get("overrides") or {})
    if training:
        overrides.update(config["hyperparams"].get("env_kwargs") or {})
    return scenario_from(config["scenario"], overrides)


def view_of(config: dict[str, Any]) -> dict[str, Any]:
    """What a run's policy reads and drives (`policies.learned.checkpoint.VIEW_KEYS`)."""
    return {key: config.get(key) for key in VIEW_KEYS}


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

    # Manifests ------------------------------------------------------------------------------

    def seal(self) -> None:
        """Write the root `manifest.json` of the finished run: every file but tb/, the lock and
        temporary files (names starting with a dot)."""
        names = [
            path.relative_to(self.path).as_posix()
            for path in sorted(self.path.rglob("*"))
            if path.is_file()
            and not path.is_symlink()
            and not any(part.startswith(".") for part in path.relative_to(self.path).parts)
            and path.relative_to(self.path).parts[0] != "tb"
            and path != self.path / MANIFEST
        ]
        self._write(self.path / MANIFEST, manifest_bytes(self.path, names))

    def unseal(self) -> None:
        """Remove the root manifest: the run is being changed (`--resume`)."""
        (self.path / MANIFEST).unlink(missing_ok=True)

    # Checkpoints ----------------------------------------------------------------------------

    def write_policy(self, folder: Path, policy: Any, config: dict[str, Any]) -> None:
        """The policy's safe files (safetensors weights, JSON network and view) in `folder`."""
        for name, data in policy_files(policy, view_of(config)).items():
            self._write(folder / name, data)

    def write_bytes(self, folder: Path, name: str, data: bytes) -> None:
        self._write(folder / name, data)

    @staticmethod
    def _write(path: Path, data: bytes) -> None:
        with atomic_write(path) as f:
            f.write(data)

    def checkpoint(self, folder: Path) -> Checkpoint:
        """A checkpoint folder of this run, its files read through its manifest."""
        return Checkpoint(folder, OLD_FORMAT)

    def new_checkpoint(self, step: int) -> Path:
        """An empty folder for the checkpoint at `step` (replacing a stale one)."""
        folder = self.checkpoints / f"{step:012d}"
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        return folder

    def seal_checkpoint(self, folder: Path) -> None:
        """Write the checkpoint folder's manifest: every file in it, by SHA-256."""
        names = [p.name for p in sorted(folder.iterdir())
                 if p.is_file() and not p.name.startswith(".") and p.name != MANIFEST]  # fmt: skip
        self._write(folder / MANIFEST, manifest_bytes(folder, names))

    def commit_checkpoint(self, folder: Path, step: int, extra: dict | None = None) -> None:
        """Write the folder's manifest, point `latest.json` at it; prune older ones."""
        self.seal_checkpoint(folder)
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
