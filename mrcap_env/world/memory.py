"""A NumPy view of chosen double fields of many Chipmunk C structs (bodies, joints).

`mrcap_env.world.bodies` and `mrcap_env.world.pins` read (and write) values that Chipmunk
keeps at fixed byte offsets of its structs through one fancy index into such a view, in place
of one C call per object. Each accessor checks what it reads against Pymunk's own getters.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pymunk._chipmunk_cffi import ffi


def address(cdata: object) -> int:
    """The address of a Chipmunk struct behind a Pymunk cdata pointer."""
    return int(ffi.cast("uintptr_t", cdata))


class StructWindow:
    """`index` (n, k) into `memory`: field k of struct n, for structs at `addresses`.

    Args:
        addresses: (n,) struct addresses; the structs must stay alive while the window is used.
        offsets: (k,) byte offsets of the fields (doubles) inside each struct.
        writable: Whether `memory` may be written.
    """

    def __init__(self, addresses: Sequence[int], offsets: Sequence[int], writable: bool) -> None:
        self.addresses = np.asarray(addresses, dtype=np.int64).reshape(-1).copy()
        self.offsets = np.asarray(offsets, dtype=np.int64)
        self.writable = writable
        self.aligned = True
        self._build()

    def replace(self, rows: Sequence[int] | np.ndarray, addresses: Sequence[int]) -> None:
        """Point `rows` at other structs."""
        rows = np.asarray(rows, dtype=int)
        self.addresses[rows] = addresses
        fields = self.addresses[rows, None] + self.offsets
        inside = self._base <= fields.min() and fields.max() < self._base + 8 * len(self.memory)
        if self.aligned and inside and not np.any(fields % 8):
            self.index[rows] = (fields - self._base) // 8
        else:
            self._build()

    def _build(self) -> None:
        fields = self.addresses[:, None] + self.offsets
        self.aligned = not np.any(fields % 8)
        self._base = int(fields.min()) if fields.size else 0
        if fields.size == 0 or not self.aligned:
            self.memory = np.zeros(0)
            self.index = np.zeros(fields.shape, dtype=np.int64)
            return
        span = int(fields.max()) - self._base + 8
        self.memory = np.frombuffer(ffi.buffer(ffi.cast("char *", self._base), span), np.float64)
        self.memory.flags.writeable = self.writable
        self.index = (fields - self._base) // 8
