"""Checkpoints of `ppo-vec` in its run folder (`training.learning.runs`): nothing that loading
could execute.

```
checkpoints/<step>/
  model.safetensors   the network, observation normaliser included (`policies.learned.gaussian`)
  network.json        its shape (`NetworkConfig`)
  optimizer.pt        Adam's state: a plain state_dict of tensors and numbers, read back with
                      `torch.load(weights_only=True)`
  trainer.safetensors the reward scale's statistics and the sampling generator's state
  trainer.json        env steps and iterations done
```
Every file is written atomically, then the folder's `manifest.json` (SHA-256 of each), before
`latest.json` points at the folder; a finished run's root manifest covers them all.
"""

from __future__ import annotations

import dataclasses
import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load, save_file

from policies.learned.checkpoint import Checkpoint as SafeCheckpoint
from policies.learned.gaussian import NETWORK_FILE, WEIGHTS_FILE, load_network
from policies.learned.loaders import OLD_FORMAT
from training.common.atomic import atomic_path, atomic_write
from training.learning.runs import RunFolder

OPTIMIZER_FILE = "optimizer.pt"
TRAINER_TENSORS = "trainer.safetensors"
TRAINER_FILE = "trainer.json"
GENERATOR_KEY = "generator_state"


@dataclasses.dataclass
class Checkpoint:
    """What a `ppo-vec` checkpoint restores."""

    network: Any
    """The network (`GaussianActorCritic`, or `TeamActorCritic` of `mappo`/`ippo`)."""
    optimizer_state: dict[str, Any]
    tensors: dict[str, torch.Tensor]
    """The trainer's tensors: the reward scale (`reward_*`) and `generator_state`."""
    counters: dict[str, int]
    """`global_step` and `iteration`."""


def _contiguous(tensors: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {key: value.detach().contiguous() for key, value in tensors.items()}


def save_checkpoint(
    run: RunFolder,
    network: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    tensors: dict[str, torch.Tensor],
    counters: dict[str, int],
) -> Path:
    """Write a complete checkpoint folder at `counters["global_step"]` and point `latest.json`
    at it."""
    step = int(counters["global_step"])
    folder = run.new_checkpoint(step)
    with atomic_path(folder / WEIGHTS_FILE) as temp:
        save_file(_contiguous(network.state_dict()), str(temp))
    with atomic_write(folder / NETWORK_FILE, "w") as f:
        json.dump(network.config.to_json(), f, indent=2)
    with atomic_path(folder / OPTIMIZER_FILE) as temp:
        torch.save(optimizer.state_dict(), temp)
    with atomic_path(folder / TRAINER_TENSORS) as temp:
        save_file(_contiguous(tensors), str(temp))
    with atomic_write(folder / TRAINER_FILE, "w") as f:
        json.dump({key: int(value) for key, value in counters.items()}, f, indent=2)
    run.commit_checkpoint(folder, step)
    return folder


def load_checkpoint(
    folder: Path, load_network: Callable[[Callable[[str], bytes], Path], Any] = load_network
) -> Checkpoint:
    """The checkpoint in `folder` (as `save_checkpoint` wrote it), each file checked against
    the folder's manifest before it is read; `load_network` rebuilds its network
    (`policies.learned.gaussian`'s, or `policies.learned.team`'s)."""
    files = SafeCheckpoint(folder, OLD_FORMAT)
    return Checkpoint(
        network=load_network(files.read, folder),
        optimizer_state=torch.load(io.BytesIO(files.read(OPTIMIZER_FILE)), weights_only=True),
        tensors=load(files.read(TRAINER_TENSORS)),
        counters=json.loads(files.read(TRAINER_FILE)),
    )
