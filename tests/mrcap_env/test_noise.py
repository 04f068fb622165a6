"""Sensor and actuator noise: validation, files, measured statistics, determinism, parity."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import mrcap_env
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.errors import UsageError
from mrcap_env.noise import Actuators, PoseSensor, noise_generators
from mrcap_env.scenario.config import NOISE_PRESETS, Noise
from mrcap_env.scenario.files import ScenarioFileError, dump_scenario, load_scenario
from mrcap_env.scenario.presets import make_scenario
from mrcap_env.state import WorldState
from mrcap_env.world.batch import BatchWorld
from mrcap_env.world.physics import World

ACTUATED = Noise(wheel_speed_std=0.2, motor_lag=0.1, wheel_radius_std=0.001)


def _state(n: int = 4) -> WorldState:
    zeros = np.zeros(n)
    return WorldState(
        time=0.0, payload_pose=np.array([1.0, 2.0, 0.3]), payload_twist=np.zeros(3),
        robot_poses=np.tile([1.0, 2.0, 0.3], (n, 1)), robot_wheels=np.zeros((n, 2)),
        robot_commands=np.zeros((n, 2)), robot_alive=np.ones(n, bool), lateral_speed=zeros,
        joint_force=zeros, joint_error=zeros, clearance=math.inf, contact=False,
    )  # fmt: skip


def test_fields_are_validated_with_their_names() -> None:
    with pytest.raises(ValueError, match="noise.position_std"):
        Noise(position_std=-0.1)
    with pytest.raises(ValueError, match="noise.motor_lag"):
        Noise(motor_lag=math.nan)
    with pytest.raises(ValueError, match="noise.delay"):
        make_scenario("open", noise=Noise(delay=0.15))
    with pytest.raises(UsageError, match="vicon"):
        make_scenario("open", noise="vicom")
    with pytest.raises(UsageError, match="position_std"):
        make_scenario("open", noise={"position_sdt": 0.1})


@pytest.mark.parametrize("noise", ["vicon", "gazebo", {"position_bias": [0.1, -0.2], "delay": 0.2}])
def test_noise_round_trips_through_scenario_files(noise) -> None:
    scenario = make_scenario("exp2", noise=noise)
    assert scenario.noise.active
    assert load_scenario(dump_scenario(scenario)) == scenario
    assert load_scenario("goal: [1, 0]\nnoise: vicon\n").noise == NOISE_PRESETS["vicon"]
    with pytest.raises(ScenarioFileError, match="noise"):
        load_scenario("goal: [1, 0]\nnoise: {position_std: -1}\n")


def test_no_noise_draws_nothing_from_the_episode_generator() -> None:
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    assert noise_generators(make_scenario("open"), rng) == (None, None)
    assert rng.bit_generator.state == before


def test_pose_noise_has_the_set_standard_deviation() -> None:
    noise = Noise(position_std=0.004, heading_std=0.01)
    sensor = PoseSensor(noise, 0.1, np.random.default_rng(1))
    true = _state()
    samples = np.array([sensor.measure(true).robot_poses for _ in range(500)]) - true.robot_poses
    np.testing.assert_allclose(samples[..., :2].std(), 0.004, rtol=0.05)
    np.testing.assert_allclose(samples[..., 2].std(), 0.01, rtol=0.05)
    assert abs(samples[..., :2].mean()) < 0.004 * 0.05


def test_bias_delay_and_drift() -> None:
    rng = np.random.default_rng(0)
    biased = PoseSensor(Noise(position_bias=(0.1, -0.2), heading_bias=0.05), 0.1, rng)
    np.testing.assert_allclose(biased.measure(_state()).payload_pose, [1.1, 1.8, 0.35])
    delayed = PoseSensor(Noise(delay=0.3), 0.1, np.random.default_rng(0))
    shown = []
    for k in range(6):
        state = _state()
        moved = WorldState(**{**state.__dict__, "payload_pose": np.array([0.1 * k, 0.0, 0.0])})
        shown.append(delayed.measure(moved).payload_pose[0])
    np.testing.assert_allclose(shown, [0.0, 0.0, 0.0, 0.0, 0.1, 0.2], atol=1e-15)
    sensors = [PoseSensor(Noise(drift_std=0.01), 0.1, np.random.default_rng(s)) for s in range(400)]
    for _ in range(101):  # 100 drift steps: 10 s
        for sensor in sensors:
            sensor.measure(_state())
    drift = np.array([s.drift for s in sensors])
    np.testing.assert_allclose(drift.std(), 0.01 * math.sqrt(10.0), rtol=0.1)


def test_actuators_lag_err_and_mismatch_as_set() -> None:
    many = Actuators(ACTUATED, 2000, 0.033, 0.02, np.random.default_rng(0))
    np.testing.assert_allclose((many.radii - 0.033).std(), 0.001, rtol=0.05)
    many.new_period()
    np.testing.assert_allclose(many.error.std(), 0.2, rtol=0.05)
    lag = Actuators(Noise(motor_lag=0.1), 1, 0.033, 0.02, np.random.default_rng(0))
    for _ in range(5):  # one time constant
        speeds = lag.wheel_speeds(np.ones((1, 2)))
    np.testing.assert_allclose(speeds, 1 - math.exp(-1), rtol=1e-12)


def test_noise_changes_the_run_deterministically_and_the_metrics_see_the_truth() -> None:
    def run(noise, seed):
        env = TransportEnv("open", noise=noise)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(30):
            obs, *_ = env.step(np.full(env.action_space.shape, 0.5, np.float32))
            out.append(obs)
        return np.array(out), env.state, env.measured_state

    a, true_a, seen_a = run("gazebo", 3)
    b, _, _ = run("gazebo", 3)
    quiet, true_quiet, _ = run(Noise(), 3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, quiet)
    assert not np.array_equal(true_a.payload_pose, true_quiet.payload_pose)  # actuators act
    assert not np.array_equal(seen_a.payload_pose, true_a.payload_pose)  # the sensor measures


def test_zero_noise_is_bit_identical_to_no_noise() -> None:
    runs = []
    for overrides in ({}, {"noise": Noise(position_std=0.0)}):
        env = TransportEnv("hw-obstacles", **overrides)
        obs, _ = env.reset(seed=2)
        for _ in range(20):
            obs, *_ = env.step(np.full(env.action_space.shape, 0.3, np.float32))
        runs.append(obs)
    np.testing.assert_array_equal(*runs)


def test_batched_teams_draw_the_actuator_noise_of_the_single_world() -> None:
    sc = make_scenario("hw-failure", noise=ACTUATED)
    batch = BatchWorld([sc, make_scenario("hw-failure"), sc])
    singles = []
    for b, team in enumerate(batch.scenarios):
        start = np.array(team.start)
        obstacles = np.array(team.obstacles).reshape(-1, 3)
        _, actuation = noise_generators(team, np.random.default_rng(b))
        batch.reset_team(b, start, obstacles, actuation)
        _, actuation = noise_generators(team, np.random.default_rng(b))
        singles.append(World(team, start, obstacles, actuation))
    rng = np.random.default_rng(7)
    for step in range(150):
        wheels = rng.uniform(0.0, 1.0, (3, sc.n_robots, 2)) * sc.robot.max_wheel_speed
        batch.step(wheels)
        state = batch.state()
        for b, world in enumerate(singles):
            world.step(wheels[b].copy())
            np.testing.assert_allclose(
                state.team(b).payload_pose, world.state().payload_pose, atol=1e-6, err_msg=step
            )
    with pytest.raises(ValueError, match="rng"):
        World(sc, np.zeros(3), np.zeros((0, 3)))


def test_vector_env_teams_match_the_single_env_with_noise() -> None:
    seeds = [4, 5]
    vec = gym.make_vec(mrcap_env.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                       scenario="hw-obstacles", noise="gazebo", action_mode="twist")  # fmt: skip
    singles = [gym.make(mrcap_env.ENV_ID, scenario="hw-obstacles", noise="gazebo",
                        action_mode="twist") for _ in seeds]  # fmt: skip
    v_obs, _ = vec.reset(seed=seeds)
    for b, env in enumerate(singles):
        np.testing.assert_allclose(v_obs[b], env.reset(seed=seeds[b])[0], atol=1e-5)
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = rng.uniform(-1, 1, vec.action_space.shape).astype(np.float32)
        v_obs, *_ = vec.step(actions)
        for b, env in enumerate(singles):
            np.testing.assert_allclose(v_obs[b], env.step(actions[b])[0], atol=1e-5)
