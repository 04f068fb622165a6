"""Plain data for JSON and YAML, and the one JSON writer of every result file.

`plain` turns what results hold (nested dicts, tuples, NumPy scalars) into Python's own types;
`write_json` writes strict JSON (NaN and infinities as null) atomically.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from training.common.atomic import atomic_write


def plain(value: Any, *, strict: bool = False) -> Any:
    """`value` with tuples as lists and NumPy scalars as Python numbers, recursively.

    Args:
        value: Nested dicts, lists and tuples of scalars.
        strict: Also replace NaN and infinities by None (strict JSON has neither).
    """
    if isinstance(value, dict):
        return {_key(k): plain(v, strict=strict) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v, strict=strict) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if strict and isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _key(key: Any) -> Any:
    return key.item() if isinstance(key, np.generic) else key


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write `data` as strict, indented JSON, atomically (`training.common.atomic`)."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        json.dump(plain(data, strict=True), f, indent=2)


__all__ = ["plain", "write_json"]
