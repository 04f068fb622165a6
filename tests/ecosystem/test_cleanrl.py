"""CleanRL's scripts, written for Gymnasium 0.29, on the registered ids through the runner
`training.ecosystem.gymnasium029`.

CleanRL's own `ppo_continuous_action.py` and `sac_continuous_action.py` run when
`CLEANRL_DIR` names a CleanRL checkout (its root, with `cleanrl/` and `cleanrl_utils/`); the
other tests run a script of this folder in the same idioms, and the runner's conversions.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from mrcap_env import ENV_IDS
from training.ecosystem.gymnasium029 import SyncVectorEnv, TransformObservation, env_info

ROOT = Path(__file__).resolve().parents[2]
TINY = "mrcap/Transport-tiny-v0"
HORIZON = ENV_IDS[TINY]["max_episode_steps"]
CLEANRL = os.environ.get("CLEANRL_DIR")
RETURN = re.compile(r"global_step=(\d+), episodic_return=(\S+)")


def run(script: Path, *args: str, cwd: Path) -> str:
    """Run `script` through the runner in `cwd` (CleanRL's `cleanrl_utils` importable); its
    stdout."""
    command = [sys.executable, "-m", "training.ecosystem.gymnasium029", str(script), *args]
    path = os.pathsep.join([str(ROOT), *([CLEANRL] if CLEANRL else [])])
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": path}
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_a_gymnasium_029_script_runs_unmodified_and_logs_every_episode(tmp_path) -> None:
    out = run(ROOT / "tests/ecosystem/gymnasium029_script.py", TINY, "450", cwd=tmp_path)
    steps = [int(step) for step, _ in RETURN.findall(out)]
    assert steps == [HORIZON - 1] * 2 + [2 * HORIZON - 1] * 2  # both envs, two episodes each


def test_the_029_final_keys_hold_each_ended_envs_last_observation_and_info() -> None:
    def make():
        return gym.wrappers.RecordEpisodeStatistics(gym.make(TINY, time_limit=0.3))

    envs = SyncVectorEnv([make, lambda: gym.make(TINY)])
    assert envs.autoreset_mode == gym.vector.AutoresetMode.SAME_STEP
    envs.reset(seed=0)
    zeros = np.zeros(envs.action_space.shape, dtype=np.float32)
    for _ in range(2):
        *_, infos = envs.step(zeros)
        assert "final_observation" not in infos
    obs, _, _, truncated, infos = envs.step(zeros)
    assert truncated.tolist() == [True, False]
    assert infos["_final_observation"].tolist() == infos["_final_info"].tolist() == [True, False]
    assert infos["final_info"][1] is None and infos["final_observation"][1] is None
    last = infos["final_info"][0]
    assert last["episode"]["l"] == 3 and last["time"] == pytest.approx(0.3)
    assert last["reward_progress"] == infos["final_info"][0]["reward_progress"]
    assert infos["final_observation"][0].shape == obs[0].shape
    assert infos["time"].tolist() == pytest.approx([0.0, 0.3])  # env 0 restarted


def test_env_info_applies_the_masks_at_every_level() -> None:
    batched = {"a": np.array([1, 2]), "_a": np.array([True, False]),
               "episode": {"r": np.array([0.5, 0.0]), "_r": np.array([True, False])},
               "_episode": np.array([True, False])}  # fmt: skip
    assert env_info(batched, 0) == {"a": 1, "episode": {"r": 0.5}}
    assert env_info(batched, 1) == {}


def test_transform_observation_keeps_the_space_when_given_none() -> None:
    env = gym.make(TINY)
    wrapped = TransformObservation(env, lambda obs: np.clip(obs, -10, 10))
    assert wrapped.observation_space == env.observation_space


needs_cleanrl = pytest.mark.skipif(
    CLEANRL is None, reason="CLEANRL_DIR (a CleanRL checkout) is not set"
)


@needs_cleanrl
def test_cleanrls_ppo_continuous_action_logs_episodic_returns(tmp_path) -> None:
    steps, num_envs = 128 * (2 * HORIZON // 128 + 1), 2  # per env: just over two episodes
    out = run(Path(CLEANRL, "cleanrl/ppo_continuous_action.py"), "--env-id", TINY, "--no-cuda",
              "--num-envs", str(num_envs), "--num-steps", "128", "--num-minibatches", "4",
              "--update-epochs", "2", "--total-timesteps", str(num_envs * steps),
              cwd=tmp_path)  # fmt: skip
    lines = RETURN.findall(out)
    assert [int(s) for s, _ in lines] == [num_envs * HORIZON] * 2 + [2 * num_envs * HORIZON] * 2
    assert all(np.isfinite(float(r)) for _, r in lines)


@needs_cleanrl
def test_cleanrls_sac_continuous_action_logs_episodic_returns(tmp_path) -> None:
    out = run(Path(CLEANRL, "cleanrl/sac_continuous_action.py"), "--env-id", TINY, "--no-cuda",
              "--total-timesteps", str(2 * HORIZON + 10), "--learning-starts", "100",
              "--batch-size", "32", cwd=tmp_path)  # fmt: skip
    assert [int(s) for s, _ in RETURN.findall(out)] == [HORIZON - 1, 2 * HORIZON - 1]
