"""The impulses of many pivot joints in one NumPy gather, checked against Chipmunk's own getter.

`pymunk.batch` reads and writes bodies, not constraints, so reading B x I payload pins costs
one C call each (`cpConstraintGetImpulse`, about 0.8 us here), five times per env step: at
256 teams of 4 robots that is a tenth of the step. A pivot joint keeps its accumulated
impulse as a 2-vector `jAcc` at a fixed byte offset inside its C struct (Chipmunk 7:
`cpConstraint`, 104 bytes, then the anchors, arms and mass matrix, 96 bytes), so the
impulses of all pins are one fancy index into a read-only view of the memory that holds them.

The layout is an implementation detail of the Chipmunk build inside Pymunk, so it is checked:
the first time any pin carries an impulse, every pin is compared with `cpConstraintGetImpulse`,
and afterwards one pin per read, in turn. Any disagreement switches the reader to the per-pin
calls for good (with a warning); the numbers returned are the getter's in either case.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from pymunk._chipmunk_cffi import ffi
from pymunk._chipmunk_cffi import lib as _chipmunk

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
        self._checked = False
        self._turn = 0
        self.fast = bool(self._constraints)
        if not self.fast:
            return
        addresses = np.array([int(ffi.cast("uintptr_t", c)) for c in self._constraints])
        fields = addresses + PIVOT_IMPULSE_OFFSET
        if np.any(fields % 8):
            self.fast = False
            return
        base = int(fields.min())
        span = int(fields.max()) - base + 16
        self._memory = np.frombuffer(ffi.buffer(ffi.cast("char *", base), span), np.float64)
        self._memory.flags.writeable = False
        self._x = (fields - base) // 8
        self._y = self._x + 1

    def __len__(self) -> int:
        return len(self._constraints)

    def read(self) -> np.ndarray:
        """(n,) impulse magnitudes of the last physics step [N s]."""
        if not self.fast:
            return np.fromiter(map(_impulse, self._constraints), float, len(self._constraints))
        x, y = self._memory[self._x], self._memory[self._y]
        values = np.sqrt(x * x + y * y)  # cpvlength's operations, so equal to the last bit
        if not self._checked:
            if values.any():
                self._verify(range(len(values)), values)
                self._checked = True
        else:
            self._turn = (self._turn + 1) % len(values)
            self._verify((self._turn,), values)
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
