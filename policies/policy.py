"""What a `--policy` is: `reset(seed=None)`, `__call__(obs) -> action` and a `last_info` dict.

A module that provides policies defines a ``POLICIES`` mapping of name to `Factory`;
`policies.catalog` lists those modules and reads their tables when a name is first looked up,
so no provider imports the catalog.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np


class Policy(Protocol):
    """What `mrcap evaluate` drives."""

    last_info: dict[str, Any]

    def reset(self, seed: int | None = None) -> None: ...

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


Factory = Callable[..., Policy]
"""``factory(scenario, action_mode, mode, arg, **options) -> Policy``: `arg` is the text after
``NAME:`` (or None); a factory takes the keyword `options` it knows and ignores the others."""

__all__ = ["Factory", "Policy"]
