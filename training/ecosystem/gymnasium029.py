"""Run a script written for Gymnasium 0.29, such as CleanRL's, unmodified on Gymnasium 1.x.

    python -m training.ecosystem.gymnasium029 cleanrl/ppo_continuous_action.py \\
        --env-id mrcap/Transport-tiny-v0 --total-timesteps 4096

The script runs as `__main__` with the arguments that follow it, after `import mrcap_env` (so
that the ids are registered), with two changes of Gymnasium 1.0 undone in this process only:

- `TransformObservation(env, func)`: 1.x requires `observation_space`; here it is optional
  again (None keeps the env's).
- Vector envs: 0.29 resets an ended env in the same step and gives `infos["final_observation"]`
  and `infos["final_info"]`, object arrays with that env's last observation and info dict (None
  elsewhere). 1.x autoresets on the next step by default, and its same-step mode gives
  `final_obs` and `final_info` as one dict of batched arrays. Here `SyncVectorEnv` and
  `AsyncVectorEnv` default to same-step autoreset and give both keys in the 0.29 form.
"""

from __future__ import annotations

import runpy
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

_TransformObservation = gym.wrappers.TransformObservation
_SyncVectorEnv = gym.vector.SyncVectorEnv
_AsyncVectorEnv = gym.vector.AsyncVectorEnv


def env_info(batched: dict[str, Any], i: int) -> dict[str, Any]:
    """Env i's own info dict from a vector env's batched info (its `_key` masks applied)."""
    out: dict[str, Any] = {}
    for key, value in batched.items():
        if key.startswith("_"):
            continue
        mask = batched.get(f"_{key}")
        if mask is not None and not mask[i]:
            continue
        out[key] = env_info(value, i) if isinstance(value, dict) else value[i]
    return out


def legacy_infos(infos: dict[str, Any], num_envs: int) -> dict[str, Any]:
    """A same-step-autoreset vector env's infos with Gymnasium 0.29's `final_observation` and
    `final_info` (object arrays, one entry per ended env, None elsewhere, and `_` masks)."""
    if "final_obs" not in infos:
        return infos
    infos = dict(infos)
    ended = np.asarray(infos["_final_obs"], dtype=bool)
    final_info = np.full(num_envs, None, dtype=object)
    for i in np.flatnonzero(ended):
        final_info[i] = env_info(infos["final_info"], int(i))
    infos["final_observation"], infos["_final_observation"] = infos["final_obs"], ended.copy()
    infos["final_info"], infos["_final_info"] = final_info, ended.copy()
    return infos


class TransformObservation(_TransformObservation):
    """Gymnasium's `TransformObservation` whose `observation_space` may be left out (0.29)."""

    def __init__(
        self, env: gym.Env, func: Callable[[Any], Any], observation_space: Any = None
    ) -> None:
        super().__init__(env, func, observation_space)


class SyncVectorEnv(_SyncVectorEnv):
    """Gymnasium's `SyncVectorEnv`, same-step autoreset by default, with 0.29's final keys."""

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], **kwargs: Any) -> None:
        kwargs.setdefault("autoreset_mode", AutoresetMode.SAME_STEP)
        super().__init__(env_fns, **kwargs)

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        *out, infos = super().step(actions)
        return (*out, legacy_infos(infos, self.num_envs))


class AsyncVectorEnv(_AsyncVectorEnv):
    """Gymnasium's `AsyncVectorEnv`, same-step autoreset by default, with 0.29's final keys."""

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], **kwargs: Any) -> None:
        kwargs.setdefault("autoreset_mode", AutoresetMode.SAME_STEP)
        super().__init__(env_fns, **kwargs)

    def step_wait(self, *args: Any, **kwargs: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        *out, infos = super().step_wait(*args, **kwargs)
        return (*out, legacy_infos(infos, self.num_envs))


def install() -> None:
    """Put the 0.29 forms into `gymnasium.wrappers` and `gymnasium.vector` (this process)."""
    gym.wrappers.TransformObservation = TransformObservation
    gym.vector.SyncVectorEnv = SyncVectorEnv
    gym.vector.AsyncVectorEnv = AsyncVectorEnv


def main(argv: Sequence[str] | None = None) -> None:
    """`python -m training.ecosystem.gymnasium029 SCRIPT [ARGS...]`."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip().splitlines()[2].strip())
        raise SystemExit(0 if argv else 2)
    import mrcap_env  # noqa: F401  (registers the ids the script makes)

    install()
    sys.argv = argv
    sys.path.insert(0, str(Path(argv[0]).resolve().parent))  # as `python SCRIPT` does
    runpy.run_path(argv[0], run_name="__main__")


if __name__ == "__main__":
    main()
