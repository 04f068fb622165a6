"""The Gymnasium env `mrcap/Transport-v0`: API conformance, determinism, actions, events,
episode ends, snapshots and vectorisation."""

from __future__ import annotations

import math
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mrcap_env
from mrcap_env import PRESETS
from mrcap_env.envs.transport import ACTION_MODES, REWARD_TERMS, TransportEnv
from mrcap_env.scenario.config import Disturbance, Noise, RobotFailure
from mrcap_env.state import WorldState
from mrcap_env.world.physics import grip_limit

ENV_ID = mrcap_env.ENV_ID
INFO_KEYS = {
    *(f"reward_{k}" for k in REWARD_TERMS),
    "is_success",
    "time",
    "distance_to_goal",
    "clearance",
    "contact",
    "max_joint_force",
    "max_lateral_slip",
    "alive",
    "clipped",
}
RANDOMISED = [name for name, s in PRESETS.items()
              if s.start_jitter > 0 or s.layout is not None or s.noise != Noise()]  # fmt: skip
FIXED = [name for name in PRESETS if name not in RANDOMISED]


def make(scenario: str = "open", **kwargs: Any) -> gym.Env:
    return gym.make(ENV_ID, scenario=scenario, **kwargs)


def zeros(env: gym.Env) -> np.ndarray:
    return np.zeros(env.action_space.shape, dtype=np.float32)


def same(a: Any, b: Any) -> bool:
    """Bitwise equality of nested observations, rewards and infos."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and (a == b or (a != a and b != b))  # NaN equals NaN here


# API conformance ------------------------------------------------------------------------------


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("mode", ACTION_MODES)
@pytest.mark.parametrize("name", PRESETS)
def test_check_env(name: str, mode: str) -> None:
    """Gymnasium's checker passes without a single warning."""
    check_env(make(name, action_mode=mode).unwrapped)


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_spaces_info_and_reward_terms(mode: str) -> None:
    env = make("hw-obstacles", action_mode=mode)
    scenario = env.unwrapped.scenario
    n = scenario.n_robots
    assert env.action_space.shape == ((2 * n,) if mode == "wheels" else (3,))
    assert env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    obs, info = env.reset(seed=0)
    assert obs.shape == (env.unwrapped.layout.size,) and obs.dtype == np.float32
    assert set(info) == INFO_KEYS
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert set(info) == INFO_KEYS
    assert all(isinstance(v, bool | int | float | np.ndarray) for v in info.values())
    weights = scenario.reward
    expected = sum(getattr(weights, k) * info[f"reward_{k}"] for k in REWARD_TERMS)
    assert reward == pytest.approx(expected)
    assert isinstance(env.unwrapped.state, WorldState)
    pose = env.unwrapped.state.payload_pose
    np.testing.assert_allclose(
        env.unwrapped.layout.get(obs, "payload_to_goal"),
        env.unwrapped.goal[:2] - pose[:2],
        atol=1e-5,
    )
    assert info["distance_to_goal"] == pytest.approx(math.dist(env.unwrapped.goal[:2], pose[:2]))
    assert env.unwrapped.planned_path is None


def test_step_before_reset_raises() -> None:
    env = TransportEnv("open")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(env.action_space.shape))


# Determinism ----------------------------------------------------------------------------------


def _rollout(name: str, mode: str, seed: int, steps: int = 200) -> list:
    env = make(name, action_mode=mode)
    rng = np.random.default_rng(1234)
    record = [env.reset(seed=seed)]
    for _ in range(steps):
        action = rng.uniform(-1.2, 1.2, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        record.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            record.append(env.reset())
    return record


@pytest.mark.parametrize("mode", ACTION_MODES)
@pytest.mark.parametrize("name", PRESETS)
def test_same_seed_and_actions_are_bitwise_identical(name: str, mode: str) -> None:
    first, second = _rollout(name, mode, seed=11), _rollout(name, mode, seed=11)
    assert len(first) == len(second)
    for step, (a, b) in enumerate(zip(first, second, strict=True)):
        assert all(same(x, y) for x, y in zip(a, b, strict=True)), f"differs at step {step}"


@pytest.mark.parametrize("name", RANDOMISED)
def test_different_seeds_give_different_starts(name: str) -> None:
    env = make(name)
    first, _ = env.reset(seed=1)
    second, _ = env.reset(seed=2)
    assert not np.array_equal(first, second)


@pytest.mark.parametrize("name", FIXED)
def test_presets_without_randomness_ignore_the_seed(name: str) -> None:
    env = make(name)
    first, _ = env.reset(seed=1)
    second, _ = env.reset(seed=2)
    np.testing.assert_array_equal(first, second)


# Actions --------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ACTION_MODES)
@pytest.mark.parametrize(
    ("make_bad", "message"),
    [
        (lambda a: np.where(np.arange(a.size) == 1, np.nan, a), "NaN or inf at indices \\[1\\]"),
        (lambda a: np.where(np.arange(a.size) == 0, np.inf, a), "NaN or inf at indices \\[0\\]"),
        (lambda a: np.zeros(a.size + 1), "shape"),
        (lambda a: np.zeros((1, a.size)), "shape"),
        (lambda a: np.array(["0.1"] * a.size), "numeric"),
        (lambda a: np.array([None] * a.size), "numeric"),
    ],
)
def test_invalid_actions_raise_value_error(mode: str, make_bad: Any, message: str) -> None:
    env = make(action_mode=mode)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(make_bad(zeros(env)))
    # Nothing happened: the next valid step is the first one.
    assert env.step(zeros(env))[4]["time"] == pytest.approx(env.unwrapped.scenario.control_period)


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_out_of_range_actions_are_clipped_and_counted(mode: str) -> None:
    wild, tame = make(action_mode=mode), make(action_mode=mode)
    wild.reset(seed=0)
    tame.reset(seed=0)
    action = np.linspace(-3.0, 3.0, wild.action_space.shape[0]).astype(np.float32)
    obs_wild, _, _, _, info = wild.step(action)
    obs_tame, _, _, _, tame_info = tame.step(np.clip(action, -1.0, 1.0))
    assert info["clipped"] == np.count_nonzero(np.abs(action) > 1.0) > 0
    assert tame_info["clipped"] == 0
    np.testing.assert_array_equal(obs_wild, obs_tame)


def test_python_list_actions_are_accepted() -> None:
    env = make()
    env.reset(seed=0)
    env.step([0.5] * env.action_space.shape[0])


def _twist_run(name: str, twist: tuple[float, float, float], steps: int) -> list[WorldState]:
    env = make(name, action_mode="twist", obstacles=(), layout=None)
    env.reset(seed=0)
    states = [env.unwrapped.state]
    for _ in range(steps):
        env.step(np.array(twist, dtype=np.float32))
        states.append(env.unwrapped.state)
    return states


@pytest.mark.parametrize("name", PRESETS)
def test_twist_moves_the_payload_in_the_commanded_direction(name: str) -> None:
    """Every preset's team (obstacles removed), 10 s per command. Measured: +x within 0.1 deg,
    +y within 1.6 deg (the robots turn first), a turn in place drifts 9 mm. Tolerances: 2 deg,
    5 deg, 3 cm."""
    for twist, direction, tolerance in (((1, 0, 0), 0.0, 2.0), ((0, 1, 0), 90.0, 5.0)):
        states = _twist_run(name, twist, 100)
        moved = states[-1].payload_pose[:2] - states[0].payload_pose[:2]
        assert np.hypot(*moved) > 1.0
        assert math.degrees(math.atan2(moved[1], moved[0])) == pytest.approx(
            direction, abs=tolerance
        )
    states = _twist_run(name, (0, 0, 1), 100)
    turn = states[-1].payload_pose - states[0].payload_pose
    assert turn[2] > 1.0
    assert np.hypot(*turn[:2]) < 0.03


@pytest.mark.parametrize("name", PRESETS)
def test_payload_joint_error_stays_small_under_nominal_load(name: str) -> None:
    """Driving, strafing, turning and all at once: the pins hold every robot within 2 mm of its
    attachment point (measured: 0.4 mm at most)."""
    worst = 0.0
    for twist in ((1, 0, 0), (0, 1, 0), (0, 0, 1), (0.7, 0.7, 0.3)):
        states = _twist_run(name, twist, 60)
        worst = max(worst, max(s.joint_error.max() for s in states))
        assert max(s.joint_force.max() for s in states) < PRESETS[name].joint_max_force
    assert worst < 2e-3


def _aligned_translation_force(traction: str, rotation_steps: int) -> float:
    """Joint force after 120 periods of translation along the robots' common heading, the
    first `rotation_steps` of them with a rotation the robots cannot follow."""
    env = TransportEnv("open", action_mode="twist", traction=traction)
    env.reset(seed=0)
    heading = env.state.payload_pose[2]
    translate = np.array([0.3 * np.cos(heading), 0.3 * np.sin(heading), 0.0], np.float32)
    for k in range(120):
        rotate = k < rotation_steps
        _, _, _, _, info = env.step(translate + np.float32([0, 0, 0.5 * rotate]))
    assert np.ptp(np.unwrap(env.state.robot_poses[:, 2])) < 1e-9
    assert np.hypot(*env.state.payload_twist[:2]) == pytest.approx(
        0.3 * env.twist_scale[0], rel=1e-3
    )
    return info["max_joint_force"]


def test_a_slip_leaves_stress_that_aligned_translation_keeps() -> None:
    """Coulomb tyres: nothing from rest, but the grip limit after a few periods of rotation
    (docs/learned.md: why the learners' joint forces sit at 18 N)."""
    assert _aligned_translation_force("coulomb", 0) < 0.01
    assert _aligned_translation_force("coulomb", 3) == pytest.approx(
        grip_limit(PRESETS["open"]), rel=0.05
    )


def test_slip_tyres_release_the_stress_once_the_commands_agree() -> None:
    assert _aligned_translation_force("slip", 0) < 0.01
    assert _aligned_translation_force("slip", 3) < 0.01
    assert _aligned_translation_force("slip", 10) < 0.01


# Events ---------------------------------------------------------------------------------------


def _event(name: str, kind: type) -> Disturbance | RobotFailure:
    return next(e for e in PRESETS[name].events if isinstance(e, kind))


def _run_past(env: gym.Env, time: float) -> list[tuple[np.ndarray, dict]]:
    """(obs, info) of every step until `time` plus two control periods."""
    out = []
    while not out or out[-1][1]["time"] < time + 2 * env.unwrapped.scenario.control_period:
        obs, _, _, _, info = env.step(zeros(env))
        out.append((obs, info))
    return out


def test_hw_disturbance_jumps_the_payload_at_its_time() -> None:
    event = _event("hw-disturbance", Disturbance)
    env = make("hw-disturbance")
    env.reset(seed=0)
    start = env.unwrapped.state.payload_pose.copy()
    layout = env.unwrapped.layout
    for obs, info in _run_past(env, event.time):
        to_goal = layout.get(obs, "payload_to_goal")
        shift = np.array([event.dx, event.dy]) if info["time"] > event.time + 1e-9 else 0.0
        expected = env.unwrapped.goal[:2] - start[:2] - shift
        np.testing.assert_allclose(to_goal, expected, atol=1e-5)
    np.testing.assert_allclose(
        env.unwrapped.state.payload_pose[:2] - start[:2], (event.dx, event.dy), atol=1e-9
    )


def test_hw_failure_robot_leaves_and_its_observation_slots_are_zeroed() -> None:
    event = _event("hw-failure", RobotFailure)
    env = make("hw-failure")
    env.reset(seed=0)
    layout = env.unwrapped.layout
    i = event.robot
    for obs, info in _run_past(env, event.time):
        if info["time"] <= event.time + 1e-9:
            assert info["alive"].all() and layout.get(obs, "robot_alive")[i] == 1
            assert np.any(layout.get(obs, "robot_heading")[i] != 0)
            continue
        assert not info["alive"][i] and np.delete(info["alive"], i).all()
        for name in ("robot_offset", "robot_heading", "robot_wheels"):
            assert np.all(layout.get(obs, name)[i] == 0), name
        assert layout.get(obs, "robot_alive")[i] == 0
        assert np.isfinite(obs).all()


# Contacts -------------------------------------------------------------------------------------


def test_driving_into_a_pole_reports_contact_and_collision() -> None:
    env = make(obstacles=((2.0, 0.0, 0.1),))
    env.reset(seed=0)
    infos = [env.step(np.ones(env.action_space.shape, np.float32))[4] for _ in range(80)]
    hits = [i for i in infos if i["contact"]]
    assert hits, "the team never touched the pole"
    assert all(i["reward_collision"] == 1.0 for i in hits)
    assert all(i["reward_collision"] == 0.0 for i in infos if not i["contact"])
    assert not infos[0]["contact"] and infos[0]["clearance"] > 0
    assert min(i["clearance"] for i in hits) <= 0.0


# Episode ends ---------------------------------------------------------------------------------


def _go_to_goal(env: gym.Env, obs: np.ndarray) -> np.ndarray:
    """A proportional twist controller that sees only the observation."""
    layout = env.unwrapped.layout
    limits = env.unwrapped.scenario.twist_limits
    to_goal = layout.get(obs, "payload_to_goal")
    cos, sin = layout.get(obs, "payload_heading")
    twist = np.array([0.8 * to_goal[0], 0.8 * to_goal[1], -math.atan2(sin, cos)])
    return np.clip(twist / limits, -1.0, 1.0).astype(np.float32)


def test_success_terminates_the_episode() -> None:
    env = make("open", action_mode="twist")
    obs, _ = env.reset(seed=0)
    scenario = env.unwrapped.scenario
    for _ in range(round(scenario.time_limit / scenario.control_period)):
        obs, reward, terminated, truncated, info = env.step(_go_to_goal(env, obs))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["is_success"] and info["reward_success"] == 1.0
    assert info["distance_to_goal"] <= scenario.goal_tolerance
    assert np.hypot(*env.unwrapped.state.payload_twist[:2]) <= scenario.settle_speed
    assert reward >= scenario.reward.success


def test_time_limit_truncates() -> None:
    env = make(time_limit=1.0)
    env.reset(seed=0)
    ends = [env.step(zeros(env))[2:4] for _ in range(10)]
    assert ends[-1] == (False, True)
    assert all(end == (False, False) for end in ends[:-1])


@pytest.mark.parametrize("mode", ["detach", "unpowered"])
def test_losing_every_robot_terminates(mode: str) -> None:
    events = tuple(RobotFailure(time=0.2, robot=i, mode=mode) for i in range(2))
    env = make(n_robots=2, events=events)
    env.reset(seed=0)
    ends = [env.step(zeros(env)) for _ in range(3)]
    assert [e[2] for e in ends] == [False, False, True]
    assert not ends[-1][3] and not ends[-1][4]["is_success"]
    assert not ends[-1][4]["alive"].any()


# Snapshots and vectorisation ------------------------------------------------------------------


def test_pickle_round_trip_mid_episode() -> None:
    """The restored env's next observation matches the original's to 1e-5, not bitwise:
    Pymunk does not pickle the solver's warm-start impulses (measured difference 2e-22)."""
    env = make("hw-obstacles")
    env.reset(seed=3)
    action = np.full(env.action_space.shape, 0.7, dtype=np.float32)
    for _ in range(50):
        env.step(action)
    copy = pickle.loads(pickle.dumps(env))
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(action)
        obs_copy, reward_copy, terminated_copy, truncated_copy, info_copy = copy.step(action)
        np.testing.assert_allclose(obs_copy, obs, atol=1e-5)
        assert reward_copy == pytest.approx(reward, abs=1e-4)
        assert (terminated_copy, truncated_copy) == (terminated, truncated)
        assert info_copy["time"] == info["time"]


@pytest.mark.parametrize("vector", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_gymnasium_vector_envs(vector: type) -> None:
    envs = vector([lambda: make("open"), lambda: make("hw-obstacles")])
    try:
        obs, info = envs.reset(seed=0)
        assert obs.shape == (2, envs.single_observation_space.shape[0])
        for _ in range(3):
            obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert reward.shape == (2,)
        assert info["alive"].shape == (2, PRESETS["open"].n_robots)
        assert np.isfinite(obs).all()
    finally:
        envs.close()


def test_stable_baselines3_make_vec_env() -> None:
    from stable_baselines3.common.env_util import make_vec_env

    envs = make_vec_env(ENV_ID, n_envs=2, seed=0, env_kwargs={"scenario": "open"})
    obs = envs.reset()
    for _ in range(3):
        obs, reward, done, info = envs.step(np.zeros((2, *envs.action_space.shape)))
    assert obs.shape == (2, *envs.observation_space.shape) and reward.shape == (2,)
    envs.close()


# Team sizes -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("n_robots", "formation"),
    [(1, "square"), (2, "square"), (3, "square"), (8, "square"), (16, "square"), (64, "grid")],
)
def test_team_sizes_build_and_step(n_robots: int, formation: str) -> None:
    env = make(n_robots=n_robots, formation=formation)
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (2 * n_robots,)
    assert obs.shape == env.observation_space.shape
    for _ in range(5):
        obs, _, _, _, info = env.step(np.full(env.action_space.shape, 0.5, np.float32))
    assert env.observation_space.contains(obs)
    assert info["alive"].shape == (n_robots,)
    assert env.unwrapped.state.joint_error.max() < 2e-3
    assert env.unwrapped.state.payload_pose[0] > 0.0


# Rendering ------------------------------------------------------------------------------------


def test_rgb_array_rendering() -> None:
    pytest.importorskip("pygame")
    pytest.importorskip("mrcap_env.render")
    env = make("hw-obstacles", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(zeros(env))
    frame = env.render()
    env.close()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.shape[0] > 16 and frame.shape[1] > 16
    assert frame.std() > 0  # something was drawn


def test_render_without_mode_warns_and_returns_none() -> None:
    env = make()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.unwrapped.render() is None
