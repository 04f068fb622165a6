"""Poses and velocities of many bodies in NumPy gathers and scatters, checked against Pymunk.

`pymunk.batch` reads or writes every body of a space in one call. The batched world drives
only its control bodies (or, with slip tyres, the forces on its robots) from its robots'
headings, yet that way it has to read and write all bodies (payloads, robots, control bodies)
at each physics step: at 256 teams of 4 robots the two passes and their bookkeeping took
4.6 ms of a 32 ms env step. A Chipmunk body keeps its
position, angle and velocities as doubles at fixed byte offsets of its C struct, so the
values of chosen bodies are one fancy index into a view of the memory that holds them
(`mrcap_env.world.memory`).

The offsets are found at import by writing distinct values through Pymunk's setters into a
probe body. An accessor compares up to 64 of its bodies, and of those it is given later,
with Pymunk's getters at once; then each read checks one body, in turn, and each write reads one
body back through the getters, in turn. Any disagreement switches the accessor to Pymunk's
getters and setters for good (with a warning). Velocity writes go only to kinematic bodies,
for which Chipmunk's velocity setters do nothing but store the value; force writes go to
dynamic bodies of a space that never sleeps, for which Chipmunk's force setters do nothing
else that matters (they reset the body's idle time, which only sleeping reads).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import pymunk
from pymunk._chipmunk_cffi import ffi
from pymunk._chipmunk_cffi import lib as _chipmunk

from mrcap_env.world.memory import StructWindow, address

FIELDS = ("x", "y", "angle", "vx", "vy", "omega")
"""The values an accessor reads: position [m], angle [rad], velocity [m/s], yaw rate [rad/s]."""
FORCE_FIELDS = ("fx", "fy", "torque")
"""The values `BodyMemory.add_force` writes: force [N], torque [N m]."""

_PROBE_BYTES = 192
"""How much of a probe body's struct is searched for the probe values (cpBody is larger)."""


_CHECKED = 64
"""Bodies compared with the getters when an accessor is made or re-pointed (spread over the
rows)."""


def _probe_offsets() -> dict[str, int] | None:
    """Byte offset of each of `FIELDS` and `FORCE_FIELDS` in a Chipmunk body, or None if one is
    not found."""
    probe = (1234.5, 2345.25, 3456.125, 4567.0625, 5678.03125, 6789.015625, 7890.5, 8901.25,
             9012.125)  # fmt: skip
    values = dict(zip(FIELDS + FORCE_FIELDS, probe, strict=True))
    body = pymunk.Body(1.0, 1.0)
    body.position = (values["x"], values["y"])
    body.angle = values["angle"]
    body.velocity = (values["vx"], values["vy"])
    body.angular_velocity = values["omega"]
    body.force = (values["fx"], values["fy"])
    body.torque = values["torque"]
    memory = np.frombuffer(ffi.buffer(ffi.cast("char *", body._body), _PROBE_BYTES), np.float64)
    offsets = {}
    for name, value in values.items():
        where = np.flatnonzero(memory == value)
        if len(where) == 0:
            return None
        offsets[name] = 8 * int(where[0])  # the position appears again in the transform
    return offsets


OFFSETS = _probe_offsets()
"""Byte offsets of `FIELDS` and `FORCE_FIELDS` in Chipmunk's `cpBody`, or None when the probe
failed."""


def _spread(rows: Sequence[int]) -> list[int]:
    """At most `_CHECKED` of `rows`, evenly spread, first and last included."""
    if len(rows) <= _CHECKED:
        return list(rows)
    return [rows[i] for i in np.linspace(0, len(rows) - 1, _CHECKED).astype(int)]


def _get(body: pymunk.Body) -> tuple[float, ...]:
    (x, y), (vx, vy) = body.position, body.velocity
    return x, y, body.angle, vx, vy, body.angular_velocity


def _get_force(body: pymunk.Body) -> tuple[float, ...]:
    return (*body.force, body.torque)


def _get_velocity(body: pymunk.Body) -> tuple[float, float, float]:
    """vx, vy, omega through Chipmunk's getters (what `body.velocity` and
    `body.angular_velocity` return, without making a `Vec2d`)."""
    velocity = _chipmunk.cpBodyGetVelocity(body._body)
    return velocity.x, velocity.y, _chipmunk.cpBodyGetAngularVelocity(body._body)


class BodyMemory:
    """Reads `FIELDS` of the given bodies, and writes the velocities of kinematic ones or adds
    forces to dynamic ones.

    Args:
        bodies: The bodies, which this accessor keeps alive.
        writable: Allow `write_velocity` (every body must then be kinematic) or, with
            ``"force"``, `add_force` (every body dynamic, in a space that never sleeps).
    """

    def __init__(self, bodies: Sequence[pymunk.Body], writable: bool | str = False) -> None:
        self.bodies = list(bodies)
        self.writable = writable
        self._check_writable(self.bodies)
        self._turn = 0
        self.fast = OFFSETS is not None
        if self.fast:
            offsets = [OFFSETS[f] for f in FIELDS + FORCE_FIELDS]
            addresses = [address(b._body) for b in self.bodies]
            self._window = StructWindow(addresses, offsets, bool(writable))
            self.fast = self._window.aligned
            self._verify(_spread(range(len(self.bodies))))

    def __len__(self) -> int:
        return len(self.bodies)

    def replace(self, rows: Sequence[int] | np.ndarray, bodies: Sequence[pymunk.Body]) -> None:
        """Access other bodies in `rows` (up to 64 of them checked at once)."""
        rows = np.asarray(rows, dtype=int).tolist()
        self._check_writable(bodies)
        for row, body in zip(rows, bodies, strict=True):
            self.bodies[row] = body
        if self.fast:
            self._window.replace(rows, [address(b._body) for b in bodies])
            self.fast = self._window.aligned
            self._verify(_spread(rows))

    def read(self) -> np.ndarray:
        """(n, 6) x, y [m], angle [rad], vx, vy [m/s], omega [rad/s] of every body."""
        if not self.fast:
            return np.array([_get(b) for b in self.bodies]).reshape(-1, len(FIELDS))
        values = self._window.memory[self._window.index[:, :6]]
        if self.bodies:
            self._turn = (self._turn + 1) % len(self.bodies)
            self._verify((self._turn,), values)
        return values if self.fast else self.read()

    def read_angle(self) -> np.ndarray:
        """(n,) angle [rad] of every body (one body checked in turn)."""
        if not self.fast:
            return np.array([b.angle for b in self.bodies])
        angle = self._window.memory[self._window.index[:, 2]]
        if self.bodies:
            self._turn = (self._turn + 1) % len(self.bodies)
            if angle[self._turn] != self.bodies[self._turn].angle:
                self._fall_back()
                return self.read_angle()
        return angle

    def write_velocity(self, velocity: np.ndarray) -> None:
        """Set (n, 3) vx, vy [m/s], omega [rad/s] of every (kinematic) body."""
        if self.writable is not True:
            raise RuntimeError("this accessor does not write velocities")
        if not self.fast:
            for body, (vx, vy, omega) in zip(self.bodies, velocity.tolist(), strict=True):
                body.velocity = (vx, vy)
                body.angular_velocity = omega
            return
        self._window.memory[self._window.index[:, 3:6]] = velocity
        if self.bodies:
            self._turn = (self._turn + 1) % len(self.bodies)
            if _get_velocity(self.bodies[self._turn]) != tuple(velocity[self._turn].tolist()):
                self._fall_back()
                self.write_velocity(velocity)

    def add_force(self, force: np.ndarray) -> None:
        """Add (n, 3) fx, fy [N], torque [N m] to every (dynamic) body's force for its next step."""
        if self.writable != "force":
            raise RuntimeError("this accessor does not write forces")
        if not self.fast:
            for body, (fx, fy, torque) in zip(self.bodies, force.tolist(), strict=True):
                body.force = (body.force[0] + fx, body.force[1] + fy)
                body.torque = body.torque + torque
            return
        index = self._window.index[:, 6:]
        memory = self._window.memory
        memory[index] += force
        if self.bodies:
            self._turn = (self._turn + 1) % len(self.bodies)
            if _get_force(self.bodies[self._turn]) != tuple(memory[index[self._turn]]):
                self._fall_back()
                self.add_force(force)

    def _check_writable(self, bodies: Sequence[pymunk.Body]) -> None:
        if self.writable is True and any(b.body_type != pymunk.Body.KINEMATIC for b in bodies):
            raise ValueError("only kinematic bodies can be written")
        if self.writable == "force" and any(
            b.body_type != pymunk.Body.DYNAMIC
            or (b.space is not None and b.space.sleep_time_threshold != float("inf"))
            for b in bodies
        ):
            raise ValueError(
                "forces can be added only to dynamic bodies of a space that never sleeps"
            )

    def _verify(self, rows: Sequence[int] | range, values: np.ndarray | None = None) -> None:
        if not self.fast:
            return
        index = self._window.index
        for i in rows:
            body = self.bodies[i]
            if values is not None:
                agree = tuple(values[i]) == _get(body)
            else:
                agree = tuple(self._window.memory[index[i]]) == _get(body) + _get_force(body)
            if not agree:
                self._fall_back()
                return

    def _fall_back(self) -> None:
        warnings.warn(
            "body values in memory disagree with Pymunk's getters (another Chipmunk layout?): "
            "reading and writing them through Pymunk, one body at a time",
            RuntimeWarning,
            stacklevel=4,
        )
        self.fast = False
