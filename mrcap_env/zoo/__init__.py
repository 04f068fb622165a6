"""rl_zoo3 hyperparameters for the registered training ids, shipped with the package.

`ppo.yml` and `sac.yml` are rl_zoo3 hyperparameter files (one entry per env id, rl_zoo3's own
format); the modules `mrcap_env.zoo.ppo` and `mrcap_env.zoo.sac` hold them as the `hyperparams`
dict that rl_zoo3's `--conf-file` reads from a Python module, so the command needs no path:

    python -m rl_zoo3.train --algo ppo --env mrcap/Transport-open-twist-v0 \
        --gym-packages mrcap_env --conf-file mrcap_env.zoo.ppo
"""

from __future__ import annotations

from importlib import resources
from typing import Any

import yaml

ALGOS = ("ppo", "sac")


def load(algo: str) -> dict[str, Any]:
    """The rl_zoo3 hyperparameters of `algo` (`"ppo"` or `"sac"`), keyed by env id."""
    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r}: rl_zoo3 hyperparameters ship for {ALGOS}")
    text = resources.files(__name__).joinpath(f"{algo}.yml").read_text(encoding="utf-8")
    return yaml.safe_load(text)
