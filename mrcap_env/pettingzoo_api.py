"""The PettingZoo env as a PettingZoo-style module: `env()`, `parallel_env()`, `raw_env()`.

Used as PettingZoo's own env modules are: `pettingzoo_api.env()` the AEC env with PettingZoo's
order checks, `pettingzoo_api.raw_env()` without them, `pettingzoo_api.parallel_env()` the
native `ParallelEnv` (also `mrcap_env.parallel_env`, a plain function that picklers can send
to workers). The env is `mrcap_env.envs.parallel.TransportParallelEnv`; importing this module
registers it in PettingZoo's registries.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from mrcap_env.envs.parallel import TransportParallelEnv, env, parallel_env
from mrcap_env.scenario.config import Scenario


def raw_env(
    scenario: str | Scenario = "exp1", render_mode: str | None = None, **overrides: Any
) -> AECEnv:
    """The AEC view of `parallel_env(...)` without PettingZoo's order-enforcing wrapper."""
    return parallel_to_aec_wrapper(parallel_env(scenario, render_mode=render_mode, **overrides))


__all__ = ["TransportParallelEnv", "env", "parallel_env", "raw_env"]
