"""The impulses of many pivot joints in one NumPy gather, checked against Chipmunk's own getter.

`pymunk.batch` reads and writes bodies, not constraints, so reading B x I payload pins costs
one C call each (`cpConstraintGetImpulse`, about 0.8 us here), five times per env step: at
256 teams of 4 robots that is a tenth of the step. A pivot joint keeps its accumulated
impulse as a 2-vector `jAcc` at a fixed byte offset inside its C struct (Chipmunk 7:
`cpConstraint`, 104 bytes, then the anchors, arms and mass matrix, 96 bytes), so the
impulses of all pins are one fancy index into a read-only view of the memory that holds them
(`mrcap_env.world.memory`).

The layout is an implementation detail of the Chipmunk build inside Pymunk, so it is checked:
the first time a pin carries an impulse, it is compared with `cpConstraintGetImpulse`, and
afterwards one pin per read, in turn. Any disagreement switches the reader to the per-pin
calls for good (with a warning); the numbers returned are the getter's in either case.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from pymunk._chipmunk_cffi import lib as _chipmunk

from mrcap_env.world.memory import StructWindow, address

_impulse = _chipmunk.cpConstraintGetImpulse

PIVOT_IMPULSE_OFFSET = 200
"""Byte offset of `jAcc` (two doubles) in Chipmunk 7's `cpPivotJoint`."""


class PinImpulses:
    """Reads |jAcc| [N s] of the given `pymunk.PivotJoint`s' C constraints.

    Args:
        constraints: The joints' `_constraint` cdata pointers; the joints must stay alive
            and in their space while this reader is used.
    """

    def __init__(self, constraints: Sequence) -> None:
        self._constraints = list(constraints)
        self._unchecked = np.ones(len(self._constraints), dtype=bool)
        """Pins not yet compared with the getter while carrying an impulse."""
        self._any_unchecked = bool(self._constraints)
        self._turn = 0
        offsets = (PIVOT_IMPULSE_OFFSET, PIVOT_IMPULSE_OFFSET + 8)
        self._window = StructWindow(
            [address(c) for c in self._constraints], offsets, writable=False
        )
        self.fast = bool(self._constraints) and self._window.aligned

    def __len__(self) -> int:
        return len(self._constraints)

    def replace(self, rows: Sequence[int] | np.ndarray, constraints: Sequence) -> None:
        """Read other joints in `rows` (checked in full when they first carry an impulse)."""
        rows = np.asarray(rows, dtype=int)
        for row, constraint in zip(rows.tolist(), constraints, strict=True):
            self._constraints[row] = constraint
        self._unchecked[rows] = True
        self._any_unchecked = bool(len(rows)) or self._any_unchecked
        if self.fast:
            self._window.replace(rows, [address(c) for c in constraints])
            self.fast = self._window.aligned

    def read(self) -> np.ndarray:
        """(n,) impulse magnitudes of the last physics step [N s]."""
        if not self.fast:
            return np.fromiter(map(_impulse, self._constraints), float, len(self._constraints))
        window = self._window
        x, y = window.memory[window.index[:, 0]], window.memory[window.index[:, 1]]
        values = np.sqrt(x * x + y * y)  # cpvlength's operations, so equal to the last bit
        self._turn = (self._turn + 1) % len(values)
        self._verify((self._turn,), values)
        if self._any_unchecked:
            due = np.flatnonzero(self._unchecked & (values != 0.0))
            self._verify(due.tolist(), values)
            self._unchecked[due] = False
            self._any_unchecked = bool(self._unchecked.any())
        return values if self.fast else self.read()

    def _verify(self, indices: Sequence[int], values: np.ndarray) -> None:
        for i in indices:
            if values[i] != _impulse(self._constraints[i]):
                warnings.warn(
                    "pivot-joint impulses read from memory disagree with cpConstraintGetImpulse "
                    "(another Chipmunk layout?): reading them one call per joint",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self.fast = False
                return
