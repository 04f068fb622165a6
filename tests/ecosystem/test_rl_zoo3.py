"""rl_zoo3's `train` and `enjoy` with the hyperparameter files that ship in `mrcap_env.zoo`."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mrcap_env import ENV_IDS
from mrcap_env.errors import UsageError
from mrcap_env.zoo import ALGOS, load

ROOT = Path(__file__).resolve().parents[2]


def test_every_training_and_short_id_has_ppo_and_sac_hyperparameters() -> None:
    training = [i for i, a in ENV_IDS.items() if a["kwargs"]["scenario"] in ("open", "random")]
    training += [i for i in ENV_IDS if i.startswith("mrcap/Transport-tiny-")]
    assert len(training) == 8
    for algo in ALGOS:
        table = load(algo)
        assert set(training) <= set(table), algo
        assert all(table[i]["n_timesteps"] > 0 for i in training)
    with pytest.raises(ValueError, match="'td3'"):
        load("td3")


def test_the_docs_first_run_trains_logs_episodes_and_replays(
    tmp_path, doc_blocks, run_block
) -> None:
    """The train and enjoy lines of docs/ecosystem.md, pasted as they are."""
    first = doc_blocks("rl_zoo3", "bash")[0]
    done = run_block(first, "bash", tmp_path)
    assert "Loading hyperparameters from: mrcap_env.zoo.ppo" in done.stdout
    assert "Using 'default'" not in done.stdout and "('n_envs', 8)" in done.stdout
    run = tmp_path / "logs/ppo/mrcap-Transport-tiny-twist-v0_1"
    episodes = [line for f in run.glob("*.monitor.csv") for line in f.read_text().splitlines()[2:]]
    assert len(episodes) == 16 and all(line.split(",")[1] == "200" for line in episodes)
    assert "2 Episodes" in done.stdout and "Mean episode length: 200.00" in done.stdout


def test_without_conf_file_rl_zoo3_takes_its_own_default(tmp_path) -> None:
    """What the docs warn of: rl_zoo3 does not look for the package's hyperparameters."""
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env",
               "mrcap/Transport-tiny-v0", "--gym-packages", "mrcap_env", "-n", "64",
               "--eval-freq", "-1", "--log-folder", str(tmp_path), "--hyperparams",
               "n_steps:64"]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "rl_zoo3/hyperparams/ppo.yml" in done.stdout
    assert "Using 'default' hyperparameters" in done.stdout


@pytest.mark.parametrize(("algo", "extra"), [
    ("sac", ["-n", "150", "--hyperparams", "learning_starts:100", "batch_size:32",
             "policy_kwargs:dict(net_arch=[32])"]),
])  # fmt: skip
def test_rl_zoo3_train_runs_on_a_training_id(algo: str, extra: list[str], tmp_path) -> None:
    env_id = "mrcap/Transport-open-twist-v0"
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", env_id,
               "--gym-packages", "mrcap_env", "--conf-file", f"mrcap_env.zoo.{algo}",
               "--seed", "0", "--eval-freq", "-1", "--log-folder", str(tmp_path),
               *extra]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"Loading hyperparameters from: mrcap_env.zoo.{algo}" in done.stdout
    (run,) = (tmp_path / algo).iterdir()
    assert (run / f"{env_id.replace('/', '-')}.zip").exists()
    assert (run / env_id.replace("/", "-") / "vecnormalize.pkl").exists()


def test_zoo_record_reads_a_run_folder(tmp_path) -> None:
    from training.learning.zoo_results import main, zoo_record

    np.savez(tmp_path / "evaluations.npz", timesteps=np.array([25_000, 50_000]),
             results=np.array([[-3.0, -3.0], [9.5, 9.5]]), ep_lengths=np.array([[600, 600],
             [180, 180]]), successes=np.array([[False, False], [True, True]]))  # fmt: skip
    (tmp_path / "0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n1.0,600,12.5\n2.0,600,30.0\n')
    record = zoo_record(tmp_path)
    assert record["first_success_timesteps"] == 50_000 and record["training_episodes"] == 2
    assert record["wall_time_s"] == 30.0 and record["evaluations"][1]["mean_length"] == 180.0
    assert main([str(tmp_path), "--out", str(tmp_path / "out.json")]) == 0
    with pytest.raises(UsageError, match="no evaluations.npz"):
        zoo_record(tmp_path / "missing")
