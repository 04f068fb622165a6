"""Sensor and actuator noise of a scenario's `Noise`, drawn from the episode's generator.

`noise_generators` splits one child generator per episode off the episode's own, only when
some noise is on (so a noiseless episode draws exactly what it drew before), then two
independent streams: the pose sensor's and the actuators'. The single world and the batched
world draw the same numbers in the same order from them, so a team in a batch matches the
same team alone.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from mrcap_env.scenario.config import Noise, Scenario
from mrcap_env.state import WorldState


def noise_generators(
    scenario: Scenario, rng: np.random.Generator
) -> tuple[np.random.Generator | None, np.random.Generator | None]:
    """(sensor generator or None, actuator generator or None) of an episode.

    Draws one integer from `rng` when any noise is on, nothing otherwise.
    """
    noise = scenario.noise
    if not noise.active:
        return None, None
    sensor, actuator = np.random.default_rng(int(rng.integers(2**63))).spawn(2)
    return (sensor if noise.measures else None), (actuator if noise.actuates else None)


class PoseSensor:
    """Measured poses: the true ones plus white noise, a bias, a drifting offset and a delay.

    Only the poses (payload and robots) are measured this way; the other fields of the state
    (time, twist, wheel speeds, flags) pass through as they are.

    Each `measure` call is one observation (one control period after the previous one). It
    draws, in this order: the drift increment (2,), the payload pose noise (3,), the robot
    pose noise (I, 3), always all of them, so the draws do not depend on the state.

    Args:
        noise: The scenario's noise.
        control_period: Time between measurements [s].
        rng: The sensor's generator (`noise_generators`).
    """

    def __init__(self, noise: Noise, control_period: float, rng: np.random.Generator) -> None:
        self.noise, self.rng = noise, rng
        self._walk = noise.drift_std * math.sqrt(control_period)
        self._bias = np.array([*noise.position_bias, noise.heading_bias], dtype=float)
        self.drift = np.zeros(2)
        self._queue: deque[tuple[np.ndarray, np.ndarray]] = deque(
            maxlen=round(noise.delay / control_period) + 1
        )

    def measure(self, state: WorldState) -> WorldState:
        """The state the observation shows now: noisy poses, `delay` seconds old."""
        n, rng = self.noise, self.rng
        step = rng.normal(0.0, 1.0, 2) * self._walk
        payload = rng.normal(0.0, 1.0, 3)
        robots = rng.normal(0.0, 1.0, (len(state.robot_poses), 3))
        if self._queue:
            self.drift = self.drift + step
        scale = np.array([n.position_std, n.position_std, n.heading_std])
        offset = self._bias + np.array([*self.drift, 0.0])
        measured = (
            state.payload_pose + offset + payload * scale,
            state.robot_poses + offset + robots * scale,
        )
        if not self._queue:
            self._queue.extend([measured] * self._queue.maxlen)
        else:
            self._queue.append(measured)
        pose, robot_poses = self._queue[0]
        return dataclasses.replace(state, payload_pose=pose, robot_poses=robot_poses)


class Actuators:
    """Realised wheel speeds: a first-order lag behind the commands, a per-period speed error,
    and per-wheel radius errors drawn once (I, 2) at construction.

    Args:
        noise: The scenario's noise.
        n_robots: Team size I.
        wheel_radius: Nominal wheel radius [m].
        dt: Physics step [s].
        rng: The actuators' generator (`noise_generators`).
    """

    def __init__(
        self, noise: Noise, n_robots: int, wheel_radius: float, dt: float, rng: np.random.Generator
    ) -> None:
        self.noise, self.rng = noise, rng
        self.radii = wheel_radius + noise.wheel_radius_std * rng.normal(0.0, 1.0, (n_robots, 2))
        self._alpha = 1.0 - math.exp(-dt / noise.motor_lag) if noise.motor_lag > 0 else 1.0
        self.realised = np.zeros((n_robots, 2))
        self.error = np.zeros((n_robots, 2))

    def new_period(self) -> None:
        """Draw the wheel speed errors (I, 2) held for the next control period."""
        if self.noise.wheel_speed_std > 0:
            self.error = self.noise.wheel_speed_std * self.rng.normal(0.0, 1.0, self.error.shape)

    def wheel_speeds(self, commands: np.ndarray) -> np.ndarray:
        """Advance the lag by one physics step toward `commands` (I, 2); realised speeds."""
        self.realised += self._alpha * (commands - self.realised)
        return self.realised + self.error


def unicycle(wheels: np.ndarray, radii: np.ndarray, track: float | np.ndarray) -> tuple:
    """Forward speed v [m/s] and yaw rate ω [rad/s] of wheels (n, 2) with radii (n, 2) [m]."""
    left, right = radii[:, 0] * wheels[:, 0], radii[:, 1] * wheels[:, 1]
    return (left + right) / 2.0, (right - left) / track


__all__ = ["Actuators", "PoseSensor", "noise_generators", "unicycle"]
