"""Shape and value checks shared by the metric functions; a ValueError names the field."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def check_shape(name: str, arr: np.ndarray, shapes: Sequence[Sequence[int | None]]) -> None:
    """Raises ValueError naming `name` unless `arr` matches one of `shapes` (None: any size)."""
    for shape in shapes:
        if arr.ndim == len(shape) and all(
            s is None or s == n for s, n in zip(shape, arr.shape, strict=True)
        ):
            return
    want = " or ".join(
        "(" + ", ".join("*" if s is None else str(s) for s in sh) + ")" for sh in shapes
    )
    raise ValueError(f"{name} must have shape {want}, got {arr.shape}")


def as_array(name: str, value: ArrayLike, shape: Sequence[int | None]) -> FloatArray:
    """Returns `value` as float64 after checking its shape (None: any size)."""
    arr = np.asarray(value, dtype=np.float64)
    check_shape(name, arr, [shape])
    return arr


def same_length(names: Sequence[str], arrays: Sequence[np.ndarray]) -> int:
    """Returns the common leading length, raising ValueError naming the fields if they differ."""
    lengths = {a.shape[0] for a in arrays}
    if len(lengths) != 1:
        got = ", ".join(f"{n}: {a.shape[0]}" for n, a in zip(names, arrays, strict=True))
        raise ValueError(f"{' and '.join(names)} must have the same length T, got {got}")
    return lengths.pop()


def nonempty(name: str, arr: np.ndarray) -> None:
    """Raises ValueError naming `name` if `arr` has no samples."""
    if arr.shape[0] == 0:
        raise ValueError(f"{name} must contain at least one sample, got shape {arr.shape}")


def obstacle_xy(obstacles: ArrayLike) -> FloatArray:
    """Obstacle centres (M, 2) from (M, 2) or (M, 3) rows; any empty array means no obstacles."""
    arr = np.asarray(obstacles, dtype=np.float64)
    if arr.size == 0:
        return np.empty((0, 2))
    check_shape("obstacles", arr, [(None, 2), (None, 3)])
    return arr[:, :2]
