"""One team's world: a payload pinned on differential-drive robots among static poles.

`World` is the batched world (`mrcap_env.world.batch.BatchWorld`) with one team: the same
Pymunk space settings, bodies, joints, tyre model, wheel-command ramp, events, joint-force
peaks and measurements, by the same code. Team 0 of a batch sits at the origin, so a `World`
and a batch of one give the same numbers to the last bit. Top view, no gravity, SI units.
"""

from __future__ import annotations

import numpy as np
import pymunk

from mrcap_env.scenario.config import Disturbance, RobotFailure, Scenario
from mrcap_env.state import BatchState, WorldState
from mrcap_env.world.batch import COLLISION_SLOP, CONTACT_DISTANCE, BatchWorld, robot_parts
from mrcap_env.world.traction import GRAVITY, grip_limit

__all__ = ["COLLISION_SLOP", "CONTACT_DISTANCE", "GRAVITY", "World", "grip_limit", "robot_parts"]


class World:
    """One episode's physics: built fresh from a scenario and a start pose at every reset.

    Args:
        scenario: Team, payload, traction and time step.
        start: (3,) payload start pose x [m], y [m], heading [rad]; robots face the same way.
        obstacles: (M, 3) static circles x [m], y [m], radius [m].
        rng: The actuators' generator (`mrcap_env.noise.noise_generators`); needed when the
            scenario's noise acts on the wheels, ignored otherwise.
    """

    def __init__(
        self,
        scenario: Scenario,
        start: np.ndarray,
        obstacles: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.scenario = scenario
        self.obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        self.offsets = scenario.formation_offsets
        self.batch = BatchWorld([scenario])
        """The batch of one this world steps."""
        self.batch.reset_team(0, np.asarray(start, dtype=float), self.obstacles, rng)

    # The team's objects and status (views of the batch's team 0) ------------------------------

    @property
    def space(self) -> pymunk.Space:
        """The Pymunk space of the team."""
        return self.batch.spaces[0]

    @property
    def payload(self) -> pymunk.Body:
        return self.batch.team_objects(0).payload

    @property
    def robots(self) -> list[pymunk.Body]:
        """Every robot's body, detached ones included (no longer in the space)."""
        return self.batch.team_objects(0).robots

    @property
    def controls(self) -> list[pymunk.Body]:
        """Every robot's kinematic control body."""
        return self.batch.team_objects(0).controls

    @property
    def pins(self) -> list[pymunk.PivotJoint]:
        """Every robot's payload pin."""
        return self.batch.team_objects(0).pins

    @property
    def time(self) -> float:
        """Sim time [s]."""
        return float(self.batch.time[0])

    @property
    def alive(self) -> np.ndarray:
        """(I,) True while a robot is attached and powered."""
        return self.batch.alive[0]

    @property
    def attached(self) -> np.ndarray:
        """(I,) True while a robot is pinned to the payload."""
        return self.batch.attached[0]

    @property
    def commands(self) -> np.ndarray:
        """(I, 2) wheel speeds the drives are set to, after clipping and rate limits [rad/s]."""
        return self.batch.commands[0]

    # Stepping and events ----------------------------------------------------------------------

    def step(self, wheel_commands: np.ndarray) -> None:
        """Hold wheel commands (I, 2) [rad/s] for one control period: `BatchWorld.step` (its
        clipping, acceleration ramp, events and joint-force peaks) for this one team."""
        shape = self.batch.commands.shape[1:]
        if np.shape(wheel_commands) != shape:
            raise ValueError(
                f"wheel_commands must have shape {shape}, got {np.shape(wheel_commands)}"
            )
        self.batch.step(np.asarray(wheel_commands)[None])

    def schedule(self, event: Disturbance | RobotFailure) -> None:
        """Add an event to the episode; one due now applies at the next physics step."""
        self.batch.schedule(0, event)

    def fail_robot(self, index: int, mode: str) -> None:
        """Detach and remove robot `index`, or leave it attached with unpowered wheels."""
        self.batch.fail_robot(0, index, mode)

    # Measurements -----------------------------------------------------------------------------

    def batch_state(self) -> BatchState:
        """Everything measured, as the one team of a `BatchState` (what the envs compute on)."""
        return self.batch.state()

    def state(self) -> WorldState:
        """Measure everything the envs, metrics and renderer need."""
        return self.batch.state().team(0)

    # Pickling: the batch's accessors point into C memory; they are rebuilt after loading.

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["batch"] = self.batch.portable_state()
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.batch = BatchWorld.from_portable_state(state["batch"])
