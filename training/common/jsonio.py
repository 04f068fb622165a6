"""Plain data for JSON and YAML, and the one JSON writer of every result file.

`plain` turns what results hold (nested dicts, tuples, NumPy scalars) into Python's own types;
`read_json` reads a JSON file with a message naming it when it is not JSON;
`write_json` writes strict JSON (NaN and infinities as null) atomically.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from mrcap_env.errors import UsageError
from mrcap_env.inputs import MAX_RUN_JSON_BYTES, read_input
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


def read_json(path: str | os.PathLike, what: str = "file", limit: int = MAX_RUN_JSON_BYTES) -> Any:
    """The JSON document at `path`; a `UsageError` naming the file if it is not a regular file
    of at most `limit` bytes (`mrcap_env.inputs.read_input`) or not valid JSON.

    Args:
        path: The file.
        what: What the file is, for the message (``"run config"``).
        limit: Its largest size [bytes].
    """
    data = read_input(path, what, limit)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise UsageError(f"{path}: the {what} is not text (a corrupted file?)") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise UsageError(
            f"{path}: the {what} is not valid JSON ({error.msg} at line {error.lineno} "
            f"column {error.colno}; a corrupted or hand-edited file?)"
        ) from None
    except RecursionError:
        raise UsageError(f"{path}: the {what} is nested too deeply") from None


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write `data` as strict, indented JSON, atomically (`training.common.atomic`)."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        json.dump(plain(data, strict=True), f, indent=2)


__all__ = ["plain", "read_json", "write_json"]
