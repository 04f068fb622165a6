"""`mrcap/Transport-v0` as a native Gymnasium vector env on the batched world."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mrcap_env.envs.actions import ACTION_MODES, WheelCommands
from mrcap_env.envs.rules import REWARD_TERMS, TeamRules
from mrcap_env.noise import PoseSensor, noise_generators
from mrcap_env.observation.agent import AgentObservationLayout
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.protocol import check_seed
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.presets import make_scenario, sample_layout
from mrcap_env.world.batch import BatchState, BatchWorld, check_batch_actions, check_team_count

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED)


def team_scenarios(
    scenario: str | Scenario, num_envs: int, per_team: dict[str, Sequence] | None, overrides: dict
) -> list[Scenario]:
    """One scenario per team: `scenario` with `overrides`, then team b's `per_team` values."""
    base = make_scenario(scenario, **overrides)
    per_team = dict(per_team or {})
    for key, values in per_team.items():
        if not isinstance(values, Sequence) or isinstance(values, str):
            raise ValueError(f"per_team[{key!r}] must be a sequence of {num_envs} values")
        if len(values) != num_envs:
            raise ValueError(
                f"per_team[{key!r}] has {len(values)} values, need one per team ({num_envs})"
            )
    out = []
    for b in range(num_envs):
        team = {key: values[b] for key, values in per_team.items()}
        try:
            out.append(make_scenario(base, **team) if team else base)
        except ValueError as error:
            raise ValueError(f"team {b}: {error}") from error
    return out


class TransportVectorEnv(VectorEnv):
    """B teams of `mrcap/Transport-v0` stepped together in one Pymunk space.

    Team b behaves as `TransportEnv` with seed `seed + b` (or the b-th of a list of seeds):
    the same observations, rewards, terminations and info values (to 1e-6 where the single env
    is not chaotic). Spaces are the single env's, batched. Infos are flat dicts of (B, ...)
    arrays with `_key` masks (the single env's keys, so `reward_<term>` for each term).

    Autoreset: `AutoresetMode.NEXT_STEP` (Gymnasium's default: the step after a team's episode
    ends resets that team and ignores its action) or `SAME_STEP` (the ending step returns the
    reset observation, the final one in `info["final_obs"]`, the final info in
    `info["final_info"]`) or `DISABLED` (no autoreset: the caller resets ended teams with
    `reset(options={"reset_mask": ...})`, as TorchRL's `GymWrapper` prefers).

    Args:
        num_envs: Number of teams B (an integer >= 1).
        scenario: Preset name or `Scenario` of every team.
        render_mode: None or "rgb_array" (frames of team `render_team`).
        action_mode: "wheels" or "twist", as in the single env.
        autoreset_mode: See above.
        per_team: Scenario fields given per team, each a sequence of B values.
        render_team: The team `render` draws.
        max_episode_steps: Truncate each team's episode after this many steps, as Gymnasium's
            `TimeLimit` truncates the single env (`gym.make_vec` of an id passes the id's).
        **overrides: Scenario or robot fields for every team.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario = "exp1",
        render_mode: str | None = None,
        action_mode: str = "wheels",
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        per_team: dict[str, Sequence] | None = None,
        render_team: int = 0,
        max_episode_steps: int | None = None,
        **overrides: Any,
    ) -> None:
        self.num_envs = check_team_count(num_envs)
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, int | np.integer)
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps={max_episode_steps!r}: must be an integer >= 1")
        self.max_episode_steps = max_episode_steps
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r}: must be one of {ACTION_MODES}")
        if isinstance(autoreset_mode, str) and autoreset_mode.upper() in AutoresetMode.__members__:
            autoreset_mode = AutoresetMode[autoreset_mode.upper()]
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(f"autoreset_mode={autoreset_mode}: must be one of {AUTORESET_MODES}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: must be 'rgb_array' or None")
        if not 0 <= render_team < self.num_envs:
            raise ValueError(f"render_team={render_team}: must be in [0, {self.num_envs})")
        self.scenarios = team_scenarios(scenario, self.num_envs, per_team, overrides)
        self.scenario = sc = self.scenarios[0]
        self.action_mode, self.render_mode, self.render_team = action_mode, render_mode, render_team
        self.autoreset_mode = autoreset_mode
        self.metadata = {
            **self.metadata,
            "render_fps": round(1.0 / sc.control_period),
            "autoreset_mode": autoreset_mode,
        }
        n = sc.n_robots
        self.layout = ObservationLayout(n, sc.n_obstacle_obs)
        self.local_layout = AgentObservationLayout(n, sc.n_obstacle_obs)
        low, high = self.layout.bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        size = 2 * n if action_mode == "wheels" else 3
        self.single_action_space = spaces.Box(-1.0, 1.0, (size,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        scs = self.scenarios
        self._rules = rules = TeamRules(scs)
        self._wheel_limit, self._time_limit = rules.wheel_limit, rules.time_limit
        self._wheels = WheelCommands(scs, action_mode)
        self.world = BatchWorld(scs)
        self.start = np.zeros((self.num_envs, 3))
        self.goal = np.zeros((self.num_envs, 3))
        self._rngs: list[np.random.Generator] = [None] * self.num_envs
        self._sensors: list[PoseSensor | None] = [None] * self.num_envs
        self._seen: BatchState | None = None
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._distance = np.zeros(self.num_envs)
        self._geodesic = np.zeros(self.num_envs)
        self._state: BatchState | None = None
        self._renderer = None

    # Gymnasium API ----------------------------------------------------------------------------

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every team (or those in `options["reset_mask"]`); `seed` an int or B seeds."""
        if seed is None or isinstance(seed, int | np.integer):
            first = check_seed(seed, "reset(seed)")
            seeds = [None if first is None else first + b for b in range(self.num_envs)]
        else:
            if not isinstance(seed, Sequence | np.ndarray) or isinstance(seed, str):
                raise ValueError(f"reset(seed)={seed!r}: expected None, an integer or a list "
                                 f"of {self.num_envs} seeds")  # fmt: skip
            seeds = [check_seed(s, f"reset(seed)[{b}]") for b, s in enumerate(seed)]
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"seed has {len(seeds)} values, need one per team ({self.num_envs})"
                )
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"reset_mask must have shape ({self.num_envs},), got {mask.shape}")
        for b in np.flatnonzero(mask):
            if seeds[b] is not None or self._rngs[b] is None:
                self._rngs[b], _ = seeding.np_random(seeds[b])
            self._reset_team(int(b))
        self._needs_reset[mask] = False
        self._steps[mask] = 0
        self._state = state = self.world.state()
        self._distance[mask] = self._rules.distances(state, self.goal)[mask]
        self._geodesic[mask] = self._rules.geodesic(state)[mask]
        zeros = np.zeros(self.num_envs)
        terms = dict.fromkeys(REWARD_TERMS, zeros)
        info = self._info(state, terms, np.zeros(self.num_envs, int), np.zeros(self.num_envs, bool))
        return self._observe(state), info

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        actions = check_batch_actions(actions, self.action_space.shape)
        resetting = self._needs_reset
        clipped = np.count_nonzero(np.abs(actions) > 1.0, axis=1)
        wheels = self.wheel_commands(np.clip(actions, -1.0, 1.0))
        restart = resetting.any()
        if restart:
            # Next-step autoreset: these teams' actions are ignored and they only restart.
            wheels[resetting] = 0.0
            clipped[resetting] = 0
        self.world.step(wheels)
        if restart:
            for b in np.flatnonzero(resetting):
                self._reset_team(int(b))
        state = self.world.state()
        out = self._rules.outcome(state, self.goal, self._distance, wheels, self._geodesic)
        terms, success = out.terms, out.success
        terminated, truncated = out.terminated, out.truncated
        rewards = out.reward
        self._steps += 1
        if self.max_episode_steps is not None:  # as `TimeLimit`, even on a terminal step
            truncated |= self._steps >= self.max_episode_steps
        if restart:
            self._steps[resetting] = 0
            for value in (success, terminated, truncated):
                value[resetting] = False
            for value in (*terms.values(), rewards):
                value[resetting] = 0.0
        self._distance, self._geodesic = out.distance, out.geodesic
        obs = self._observe(state)
        self._state = state
        info = self._info(state, terms, clipped, success)
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._needs_reset = done
        elif self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            obs, info = self._same_step_reset(done, obs, info)
        return obs, rewards.astype(np.float64), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            from mrcap_env.render import Renderer

            self._renderer = Renderer(
                self.scenarios[self.render_team], mode="rgb_array", fps=self.metadata["render_fps"]
            )
        b = self.render_team
        return self._renderer.draw(
            self._state.team(b), self.world.obstacles(b), self.start[b], self.goal[b]
        )

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # Helpers ----------------------------------------------------------------------------------

    @property
    def state(self) -> BatchState:
        """The last measured state of every team."""
        return self._state

    def _reset_team(self, b: int) -> None:
        sc, rng = self.scenarios[b], self._rngs[b]
        if sc.layout is not None:
            start, goal, obstacles = sample_layout(sc, rng)
        else:
            start = np.array(sc.start, dtype=float)
            goal = np.array(sc.goal, dtype=float)
            obstacles = np.array(sc.obstacles, dtype=float).reshape(-1, 3)
            if sc.start_jitter > 0:
                start[:2] += rng.uniform(-sc.start_jitter, sc.start_jitter, 2)
        self.start[b], self.goal[b] = start, goal
        self._rules.new_layout(b, start, goal, obstacles)
        sensing, actuation = noise_generators(sc, rng)
        self._sensors[b] = (
            None if sensing is None else PoseSensor(sc.noise, sc.control_period, sensing)
        )
        self.world.reset_team(b, start, obstacles, actuation)

    def wheel_commands(self, actions: np.ndarray) -> np.ndarray:
        """Wheel speeds (B, I, 2) [rad/s] for normalised actions (B, A) of the action mode
        (`WheelCommands`, from the poses the last observations showed)."""
        return self._wheels(actions, self._seen if self._seen is not None else self._state)

    def _measure(self, state: BatchState, teams: np.ndarray | None) -> BatchState:
        """`state` through each team's pose sensor (the teams given, default all), as
        `TransportEnv` observes it; the last measured poses are kept for the twist actions."""
        if not any(sensor is not None for sensor in self._sensors):
            self._seen = None
            return state
        previous = self._seen if self._seen is not None else state
        pose, robots = previous.payload_pose.copy(), previous.robot_poses.copy()
        for b in range(self.num_envs) if teams is None else teams:
            sensor = self._sensors[b]
            if sensor is None:
                pose[b], robots[b] = state.payload_pose[b], state.robot_poses[b]
            else:
                measured = sensor.measure(state.team(int(b)))
                pose[b], robots[b] = measured.payload_pose, measured.robot_poses
        self._seen = dataclasses.replace(state, payload_pose=pose, robot_poses=robots)
        return self._seen

    def _observe(self, state: BatchState, teams: np.ndarray | None = None) -> np.ndarray:
        """(B, D) float32 observations (`ObservationLayout.build_batch`), through the sensors."""
        state = self._measure(state, teams)
        obstacles, valid = self.world.padded_obstacles
        return self.layout.build_batch(
            state, self.start, self.goal, obstacles, self._wheel_limit, self._time_limit, valid
        )

    def agent_observations(self, state: BatchState | None = None) -> np.ndarray:
        """(B, I, D) float32: every robot's local observation, as the multi-agent env's
        (`AgentObservationLayout.build_batch` of each team's state, goal and obstacles)."""
        state = self._state if state is None else state
        obstacles, valid = self.world.padded_obstacles
        return self.local_layout.build_batch(
            state, self.goal, obstacles, self._wheel_limit, self._time_limit, valid
        )

    def _info(
        self,
        state: BatchState,
        terms: dict[str, np.ndarray],
        clipped: np.ndarray,
        success: np.ndarray,
    ) -> dict[str, Any]:
        """`TeamRules.info`, each entry with its Gymnasium `_key` mask (every team)."""
        full = np.ones(self.num_envs, dtype=bool)
        info: dict[str, Any] = {}
        for key, value in TeamRules.info(state, terms, clipped, success, self._distance).items():
            info[key] = value
            info[f"_{key}"] = full.copy()
        return info

    def _same_step_reset(
        self, done: np.ndarray, obs: np.ndarray, info: dict[str, Any]
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the finished teams now; keep their final observation and info in `info`."""
        final_obs = obs.copy()
        final_info = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in info.items()}
        for b in np.flatnonzero(done):
            self._reset_team(int(b))
        self._steps[done] = 0
        self._state = state = self.world.state()
        self._distance[done] = self._rules.distances(state, self.goal)[done]
        self._geodesic[done] = self._rules.geodesic(state)[done]
        obs = obs.copy()
        obs[done] = self._observe(state, np.flatnonzero(done))[done]
        info = dict(info)
        info["final_obs"], info["_final_obs"] = final_obs, done.copy()
        info["final_info"], info["_final_info"] = final_info, done.copy()
        return obs, info
