"""The centralised Gymnasium env `mrcap/Transport-v0`."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mrcap_env.envs.actions import ACTION_MODES, WheelCommands
from mrcap_env.envs.rules import REWARD_TERMS, TeamRules
from mrcap_env.noise import PoseSensor, noise_generators
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.protocol import check_seed
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.files import scenario_from_mapping
from mrcap_env.scenario.layout import episode_layout
from mrcap_env.scenario.presets import make_scenario
from mrcap_env.state import BatchState, WorldState
from mrcap_env.world.physics import World


def check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Return `action` as float64 of `shape`, or raise ValueError saying what is wrong."""
    array = np.asarray(action)
    if array.dtype.kind not in "biuf":
        raise ValueError(f"action must be a real numeric array, got dtype {array.dtype}")
    if array.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {array.shape}")
    array = array.astype(np.float64)
    if not np.isfinite(array).all():
        bad = np.flatnonzero(~np.isfinite(array)).tolist()
        raise ValueError(f"action contains NaN or inf at indices {bad}")
    return array


REPLAY_LIMIT = 10_000_000
"""Most wheel values (steps x robots x 2) a running env keeps so that a copy can replay them."""


class TransportEnv(gym.Env):
    """A team of differential-drive robots carries a pinned payload to a goal past obstacles.

    ## Description
    I robots (TurtleBot3 Waffle Pi-like) are pinned at their centres by revolute joints under
    one rigid payload and rotate freely beneath it, as in MR.CAP (Jaafar, Kao, Saeedi). The
    team must bring the payload centroid to the goal without touching the circular obstacles.
    Physics: Pymunk, top view, no gravity; traction through Pymunk's tank pattern.

    ## Action Space
    | `action_mode` | space (float32) | meaning |
    |---|---|---|
    | `"wheels"` (default) | `Box(-1, 1, (2I,))` | left, right wheel speed of each robot / limit |
    | `"twist"` | `Box(-1, 1, (3,))` | payload vx, vy (world axes), yaw rate / `twist_limits` |

    The wheel speed limit is `RobotSpec.max_wheel_speed`; `Scenario.twist_limits` is the rim
    speed limit for vx and vy and the yaw rate that moves the outermost robot at it. In twist
    mode a built-in per-robot controller (`kinematics.track_point_velocity`, the Eq. 4-5
    reduction) turns the twist into wheel speeds. Finite values outside [-1, 1] are clipped
    (counted in `info["clipped"]`); NaN, inf, a wrong shape or a non-numeric dtype raise
    `ValueError`. Wheel speeds are then clipped to the limit and rate-limited by
    `max_wheel_accel` at every physics step.

    ## Observation Space
    `Box(low, high, (D,), float32)` (lengths within +-1e4 m) built by `ObservationLayout` (see
    its table): payload pose relative to the goal, payload twist, the initial straight path,
    every robot's offset, heading, wheel speeds and status, the K nearest obstacles, the time
    left. `env.unwrapped.layout.decode(obs)` names every slice.

    ## Rewards
    Sum of weighted terms (`Scenario.reward`); `info["reward_<term>"]` has each unweighted:
    `progress` (decrease of the distance to goal [m]), `collision` (1 while touching an
    obstacle), `joint_stress` (largest payload-joint force [N], the peak over the control
    period's physics steps), `effort` (sum of squared normalised wheel commands of the powered
    robots), `success` (1 on the step the goal is reached).

    ## Info
    Flat (every value a number or an array, so that vector envs, TorchRL and Minari stack it):
    `reward_progress`, `reward_collision`, `reward_joint_stress`, `reward_effort`,
    `reward_success`, `reward_geodesic`, `is_success`, `time` [s],
    `distance_to_goal` [m], `clearance` (smallest body-obstacle distance [m], inf without
    obstacles), `contact` (clearance <= 1 mm),
    `max_joint_force` [N], `max_lateral_slip` [m/s], `alive` ((I,) bool), `clipped` (number
    of action entries clipped to [-1, 1]). `env.unwrapped.state` is the full `WorldState`.

    ## Starting State
    The payload at the scenario's start pose (plus `start_jitter`), robots at their formation
    points facing the payload heading, at rest. The `random` scenario draws start, goal and
    obstacles from the seeded generator (only layouts with a free corridor are kept).

    ## Episode End
    Terminated when the centroid is within `goal_tolerance` (default 0.02 m) of the goal at a
    speed below `settle_speed` (`info["is_success"] = True`), or when no robot is left powered.
    Truncated when the sim time reaches `time_limit` (the env owns its time limit).

    ## Arguments
    `gym.make("mrcap/Transport-v0", scenario="exp1", render_mode=None, action_mode="wheels",
    **overrides)`: `scenario` is a preset name, a `Scenario`, or a plain mapping (the
    scenario-file schema of `mrcap_env.scenario.files`, or the fields of a `Scenario` as
    `dataclasses.asdict` gives them, which is what a JSON round trip of `env.spec` holds); any
    `Scenario` or `RobotSpec` field can be overridden by keyword (`n_robots=8`); an unknown
    name raises a `TypeError` ("unexpected keyword argument", with the closest field) that is
    also a `ValueError`. Registered ids with a finite `max_episode_steps`, one per preset and
    short-horizon training variants, are listed in `mrcap_env.ENV_IDS`.

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | Scenario | Mapping[str, Any] = "exp1",
        render_mode: str | None = None,
        action_mode: str = "wheels",
        **overrides: Any,
    ) -> None:
        if isinstance(scenario, Mapping):
            scenario = scenario_from_mapping(scenario)
        self.scenario = make_scenario(scenario, **overrides)
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r}: must be one of {ACTION_MODES}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode={render_mode!r}: must be one of "
                f"{self.metadata['render_modes']} or None"
            )
        self.render_mode = render_mode
        self.action_mode = action_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.scenario.control_period)}
        n = self.scenario.n_robots
        self.layout = ObservationLayout(n, self.scenario.n_obstacle_obs)
        low, high = self.layout.bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        size = 2 * n if action_mode == "wheels" else 3
        self.action_space = spaces.Box(-1.0, 1.0, (size,), np.float32)
        self.twist_scale = self.scenario.twist_limits
        self._rules = TeamRules([self.scenario])
        self._wheels = WheelCommands([self.scenario], action_mode)
        self.world: World | None = None
        self._wheel_log: list[np.ndarray] | None = []
        self.planned_path: np.ndarray | None = None
        self._renderer = None

    # Gymnasium API ----------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=check_seed(seed, "reset(seed)"))
        sc = self.scenario
        start, goal, obstacles = episode_layout(sc, self.np_random)
        self.start, self.goal, self.obstacles = start, goal, obstacles
        self._layout_batch = (start[None], goal[None], np.asarray(obstacles).reshape(1, -1, 3))
        """Start, goal and obstacles as a batch of one, as the observation takes them."""
        self._rules.new_layout(0, start, goal, obstacles)
        sensing, actuation = noise_generators(sc, self.np_random)
        self._actuation_start = copy.deepcopy(actuation)
        self.world = World(sc, start, obstacles, actuation)
        self._sensor = None if sensing is None else PoseSensor(sc.noise, sc.control_period, sensing)
        self._wheel_log: list[np.ndarray] | None = []
        self.planned_path = None
        batch = self._new_state()
        self._distance = self._rules.distances(batch, goal[None])
        self._geodesic = self._rules.geodesic(batch)
        self._steps = 0
        obs = self._observe()
        zero = np.zeros(1)
        info = self._info(batch, dict.fromkeys(REWARD_TERMS, zero), 0, zero, self._distance)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        action = check_action(action, self.action_space.shape)
        clipped = int(np.count_nonzero(np.abs(action) > 1.0))
        if clipped:
            action = np.clip(action, -1.0, 1.0)
        wheels = self.wheel_commands(action)
        self.world.step(wheels)
        if self._wheel_log is not None:  # replayed by a copy (`__setstate__`)
            self._wheel_log.append(wheels)
            if len(self._wheel_log) * wheels.size > REPLAY_LIMIT:
                self._wheel_log = None
        self._steps += 1
        batch = self._new_state()
        out = self._rules.outcome(
            batch, self.goal[None], self._distance, wheels[None], self._geodesic
        )
        self._distance, self._geodesic = out.distance, out.geodesic
        if self.render_mode == "human":
            self.render()
        info = self._info(batch, out.terms, clipped, out.success, out.distance)
        reward, terminated, truncated = out.reward[0], out.terminated[0], out.truncated[0]
        return self._observe(), float(reward), bool(terminated), bool(truncated), info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            from mrcap_env.render import Renderer

            self._renderer = Renderer(
                self.scenario, mode=self.render_mode, fps=self.metadata["render_fps"]
            )
        frame = self._renderer.draw(
            self.state, self.obstacles, self.start, self.goal, planned_path=self.planned_path
        )
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        """Pickling and `copy.deepcopy` of a running env: the copy continues bit-identically.

        Pymunk does not copy its solver's warm-start impulses, so the world itself is not
        pickled: the copy rebuilds it from the episode's layout and replays the wheel commands
        of every step so far (`__setstate__`), which the deterministic world repeats exactly.
        An episode longer than `REPLAY_LIMIT` wheel values cannot be copied.
        """
        state = self.__dict__.copy()
        state["_renderer"] = None
        if state.get("world") is not None:
            if self._wheel_log is None:
                raise TypeError(
                    f"cannot copy this running TransportEnv: its episode holds more than "
                    f"{REPLAY_LIMIT:,} wheel commands to replay (REPLAY_LIMIT); copy it earlier"
                )
            state["world"] = "replay"
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if state.get("world") == "replay":
            actuation = copy.deepcopy(self._actuation_start)
            self.world = World(self.scenario, self.start, self.obstacles, actuation)
            for wheels in self._wheel_log:
                self.world.step(wheels)
            self._wheel_log = list(self._wheel_log)

    # Helpers ----------------------------------------------------------------------------------

    @property
    def state(self) -> WorldState:
        """The last true world state (what the metrics use)."""
        if self._state is None:
            self._state = self._batch.team(0)
        return self._state

    @property
    def measured_state(self) -> WorldState:
        """The state the last observation showed: `state` with the scenario's sensor noise."""
        return self.state if self._measured is None else self._measured

    def _new_state(self) -> BatchState:
        """Measure the world (a batch of one); `state` is made from it when asked for."""
        self._batch = self.world.batch_state()
        self._state = None
        return self._batch

    def wheel_commands(self, action: np.ndarray) -> np.ndarray:
        """Wheel speeds (I, 2) [rad/s] for a normalised action of the current action mode
        (`WheelCommands`, as the vector env converts each team's)."""
        return self._wheels(action[None], self._seen)[0]

    def _observe(self) -> np.ndarray:
        """The observation of the current state, through the sensor if there is noise
        (`ObservationLayout.build_batch` of this batch of one, as the vector env's)."""
        if self._sensor is None:
            self._measured, self._seen = None, self._batch
        else:
            self._measured = self._sensor.measure(self.state)
            self._seen = self._measured.batch()
        rules = self._rules
        start, goal, obstacles = self._layout_batch
        return self.layout.build_batch(
            self._seen, start, goal, obstacles, rules.wheel_limit, rules.time_limit
        )[0]

    def _info(
        self,
        state: BatchState,
        terms: dict[str, np.ndarray],
        clipped: int,
        success: np.ndarray,
        distance: np.ndarray,
    ) -> dict[str, Any]:
        """`TeamRules.info` of this batch of one, as Python numbers."""
        info = TeamRules.info(state, terms, np.array([clipped]), success, distance, copy=False)
        return TeamRules.team_info(info, 0)
