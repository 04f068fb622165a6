"""The PettingZoo env as a PettingZoo-style module: `env()`, `parallel_env()`, `raw_env()`.

`from mrcap_env import parallel_env` gives this module, used as PettingZoo's own env modules
are (`parallel_env.env()` the AEC env with PettingZoo's order checks, `parallel_env.raw_env()`
without them, `parallel_env.parallel_env()` the native `ParallelEnv`). The module itself is
callable too, `mrcap_env.parallel_env(scenario="open")` being `parallel_env.parallel_env(...)`.
The env is `mrcap_env.envs.parallel.TransportParallelEnv`.
"""

from __future__ import annotations

import sys
import types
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


class _CallableModule(types.ModuleType):
    """This module's type: calling it calls `parallel_env`."""

    def __call__(
        self, scenario: str | Scenario = "exp1", render_mode: str | None = None, **overrides: Any
    ) -> TransportParallelEnv:
        return parallel_env(scenario, render_mode=render_mode, **overrides)


sys.modules[__name__].__class__ = _CallableModule

__all__ = ["TransportParallelEnv", "env", "parallel_env", "raw_env"]
