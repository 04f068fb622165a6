"""One policy running one episode of a layout, frame by frame, for the viewer.

A lane is what the page draws in one panel: `PhysicsLane` steps the Pymunk world
(`TransportEnv`) with a policy in closed loop, one control period per `step`, exactly as
`training.experiments.rollout.run_episode` does; `KinematicLane` runs the paper's pure
kinematic simulation (`policies.kinematic.run.run_scenario`) and then shows it one plan step
per `step`. Each keeps every frame, so the page can scrub back through the episode.

A frame is plain data (lists, numbers, text) that JSON encodes as it is:

| key | meaning |
|---|---|
| `i`, `t` | frame index, sim time [s] (kinematic world: plan time k Ts) |
| `payload` | centroid x [m], y [m], heading [rad] |
| `robots` | robot x [m], y [m], heading [rad], flattened (3 I numbers) |
| `alive` | 1 for a powered, attached robot, else 0, per robot |
| `plan` | the current plan's centroid positions [[x, y], ...] [m], or null |
| `distance` | centroid distance to the goal [m] |
| `formation_error` | largest change of an inter-robot distance since the start [m] |
| `peak_force` | largest payload-joint force at this step [N] |
| `solve_ms` | planner time of a replan at this step [ms], or null when none ran |
| `solver` | that replan's `status`, `iterations` and final `cost` (the graph's error; null where the planner reports none), or null |
| `joint_force` | each robot's payload-joint force [N] (kinematic world: zeros) |
| `wheels` | each robot's commanded left, right wheel speed [rad/s], flattened (2 I numbers; kinematic world: zeros) |
| `status` | `running`, `success`, `failed` (no robot left powered) or `timeout` |
"""  # noqa: E501

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics.measures import max_inter_robot_error
from mrcap_env.scenario.config import Disturbance, Scenario
from policies.catalog import make_policy
from policies.kinematic.run import run_scenario
from training.common.scenarios import check_planner

ROUND = 4
"""Decimals of positions and angles sent to the page (0.1 mm, 0.1 mrad)."""


def _round(values: np.ndarray) -> list:
    return np.round(np.nan_to_num(np.asarray(values, dtype=float)), ROUND).tolist()


def _formation_error(first: np.ndarray, now: np.ndarray, alive: np.ndarray) -> float:
    if len(now) < 2:
        return 0.0
    mask = np.vstack([np.ones(len(now), dtype=bool), alive])
    error = max_inter_robot_error(np.stack([first, now]), mask)
    return 0.0 if math.isnan(error) else round(error, 6)


def _solver(status: Any, iterations: Any, cost: Any) -> dict[str, Any]:
    """A replan's solver record of a frame (`status`, `iterations`, `cost`; None if unknown)."""
    cost = None if cost is None or not math.isfinite(float(cost)) else float(f"{float(cost):.6g}")
    return {
        "status": None if status is None else str(status),
        "iterations": None if iterations is None else int(iterations),
        "cost": cost,
    }


def path_of(frames: list[dict[str, Any]], end: int, limit: int = 600) -> list[list[float]]:
    """The executed centroid path of `frames[: end + 1]`, at most `limit` points (evenly
    thinned, the last one kept) [m]."""
    chosen = frames[: end + 1]
    stride = max(1, math.ceil(len(chosen) / limit))
    points = [f["payload"][:2] for f in chosen[::stride]]
    if chosen and (len(chosen) - 1) % stride:
        points.append(chosen[-1]["payload"][:2])
    return points


class PhysicsLane:
    """A policy in closed loop on the physics world, one control period per `step`.

    The policy acts on each observation as soon as it arrives (so the plan it makes is shown
    before the step it drives), which is the order of `run_episode`: same seed, same episode.

    Args:
        scenario: The layout and team.
        spec: A `--policy` name (`fg`, `mpc-c:gf`, `bc:runs/NAME`, ...).
        seed: Seed of `reset` (a random layout, the start jitter, a stochastic policy).
        mode: The expert's controller, `paper` or `continuous`.
        reference: The expert's reference path, `corridor`, `straight`, `sine` or `circle`.

    Raises:
        ValueError: The policy cannot be built for the scenario (a bad planner value, an
            unknown name, a run folder that does not exist).
    """

    world = "physics"

    def __init__(
        self, scenario: Scenario, spec: str, seed: int, *, mode: str = "paper",
        reference: str = "corridor",
    ) -> None:  # fmt: skip
        check_planner(scenario)
        self.spec = spec
        self.scenario = scenario
        self.env = TransportEnv(scenario)
        try:
            self.policy = make_policy(spec, scenario, mode=mode, reference=reference)
            obs, info = self.env.reset(seed=seed)
            self.policy.reset(seed=seed)
            env = self.env
            self.start, self.goal, self.obstacles = env.start, env.goal, env.obstacles
            self._first_xy = self.env.state.robot_poses[:, :2].copy()
            self.status = "running"
            self.steps = 0
            self.frames: list[dict[str, Any]] = []
            self._act(obs, info)
        except BaseException:
            self.env.close()
            raise

    @property
    def done(self) -> bool:
        """True once the episode ended (success, no robot left, or the time limit)."""
        return self.status != "running"

    def _act(self, obs: np.ndarray, info: dict[str, Any]) -> None:
        before = getattr(self.policy, "stats", {}).get("plans", 0)
        self.action = None if self.done else self.policy(obs)
        stats = getattr(self.policy, "stats", {})
        replanned = stats.get("plans", 0) > before
        last = getattr(self.policy, "last_info", {}) if replanned else {}
        solve = last.get("solve_time_s")
        plan = getattr(self.policy, "last_plan", None)
        state = self.env.state
        self.frames.append({
            "i": len(self.frames), "t": round(float(state.time), 6),
            "payload": _round(state.payload_pose), "robots": _round(state.robot_poses.ravel()),
            "alive": state.robot_alive.astype(int).tolist(),
            "plan": None if plan is None else _round(np.asarray(plan) + self.goal[:2]),
            "distance": round(float(info["distance_to_goal"]), 6),
            "formation_error": _formation_error(self._first_xy, state.robot_poses[:, :2],
                                                state.robot_alive),
            "peak_force": round(float(info["max_joint_force"]), 4),
            "solve_ms": None if solve is None else round(1e3 * float(solve), 3),
            "solver": _solver(last.get("status"), last.get("iterations"), last.get("cost"))
            if replanned else None,
            "joint_force": np.round(state.joint_force, 3).tolist(),
            "wheels": _round(state.robot_commands.ravel()),
            "status": self.status,
        })  # fmt: skip

    def step(self) -> dict[str, Any]:
        """Advance one control period (nothing once done); the newest frame."""
        if not self.done:
            obs, _, terminated, truncated, info = self.env.step(self.action)
            self.steps += 1
            if terminated:
                self.status = "success" if info["is_success"] else "failed"
            elif truncated:
                self.status = "timeout"
            self._act(obs, info)
        return self.frames[-1]

    def disturb(self, dx: float, dy: float, impulse: tuple[float, float]) -> Disturbance:
        """Shift the team by (dx, dy) [m] and push the payload with `impulse` [N s] now."""
        event = Disturbance(time=round(float(self.env.state.time), 9), dx=dx, dy=dy,
                            impulse=impulse)  # fmt: skip
        self.env.world.schedule(event)  # applied at the start of the next physics step
        return event

    def fail(self, robot: int, mode: str) -> float:
        """Fail robot `robot` now (`detach` or `unpowered`); the sim time [s]."""
        self.env.world.fail_robot(robot, mode)
        return float(self.env.state.time)

    def close(self) -> None:
        """Free the world."""
        self.env.close()


class KinematicLane:
    """The paper's pure kinematic simulation of a layout, one plan step per `step`.

    The whole run is computed when the lane is made (N plan steps; the planner at each);
    `step` reveals it. Args as `PhysicsLane` (`mode` and `reference` do not apply: the pure
    simulation is the staged motion along the straight reference).
    """

    world = "kinematic"

    def __init__(self, scenario: Scenario, spec: str, seed: int, **_: Any) -> None:
        check_planner(scenario)
        self.spec = spec
        self.scenario = scenario
        self.run = run_scenario(scenario, spec, seed=seed)
        result = self.run.result
        self.start, self.goal, self.obstacles = self.run.start, self.run.goal, self.run.obstacles
        Ts = self.run.params.Ts
        first = result.robot_poses[0, :, :2]
        alive = np.ones(len(first), dtype=bool)
        success = bool(self.run.record.get("success", False))
        self._frames = []
        n = len(result.centroid_poses)
        zeros = [0.0] * len(first)
        for k in range(n):
            plan = result.plans_xy[k, k:] if k < len(result.plans_xy) else None
            solve = result.solve_times_s[k] if k < len(result.solve_times_s) else None
            status = "running" if k < n - 1 else ("success" if success else "failed")
            self._frames.append({
                "i": k, "t": round(k * Ts, 6), "payload": _round(result.centroid_poses[k]),
                "robots": _round(result.robot_poses[k].ravel()),
                "alive": alive.astype(int).tolist(),
                "plan": None if plan is None else _round(plan),
                "distance": round(float(np.hypot(*(result.centroid_poses[k, :2]
                                                   - self.goal[:2]))), 6),
                "formation_error": _formation_error(first, result.robot_poses[k, :, :2], alive),
                "peak_force": 0.0,
                "solve_ms": None if solve is None else round(1e3 * float(solve), 3),
                "solver": None if solve is None else _solver(
                    result.statuses[k], result.lm_iterations[k], None),
                "joint_force": zeros, "wheels": zeros + zeros,
                "status": status,
            })  # fmt: skip
        self.steps = 0
        self.frames = self._frames[:1]

    @property
    def done(self) -> bool:
        """True once every plan step is shown."""
        return len(self.frames) == len(self._frames)

    @property
    def status(self) -> str:
        return self.frames[-1]["status"]

    def step(self) -> dict[str, Any]:
        """Show the next plan step (nothing once done); the newest frame."""
        if not self.done:
            self.frames.append(self._frames[len(self.frames)])
            self.steps += 1
        return self.frames[-1]

    def close(self) -> None:
        """Nothing to free."""


LANES = {"physics": PhysicsLane, "kinematic": KinematicLane}
"""The lane of each world."""

__all__ = ["LANES", "KinematicLane", "PhysicsLane", "path_of"]
