"""PPO, SAC and parameter-shared PPO: tiny runs end to end, determinism, `--resume`."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import torch

from mrcap_env.envs.parallel import parallel_env
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.presets import make_scenario
from policies.catalog import make_policy
from policies.learned.loaders import local_observations, open_checkpoint, run_config
from training.cli.main import main
from training.experiments.rollout import run_episode
from training.learning.hyperparams import DEFAULTS, hyperparams, parse_overrides

TINY_HP = {
    "ppo": [
        "algo_kwargs.n_steps=64",
        "algo_kwargs.batch_size=64",
        "algo_kwargs.n_epochs=2",
        "n_envs=2",
    ],
    "sac": [
        "algo_kwargs.learning_starts=64",
        "algo_kwargs.buffer_size=1000",
        "algo_kwargs.batch_size=32",
        "policy_kwargs.net_arch=[32,32]",
    ],
    "ppo-shared": [
        "algo_kwargs.n_steps=32",
        "algo_kwargs.batch_size=64",
        "algo_kwargs.n_epochs=2",
        "n_envs=2",
    ],
}


def train(algo, out, train_args, timesteps, *extra, action_mode=None):
    mode = action_mode or ("wheels" if algo == "ppo-shared" else "twist")
    hp = ["eval.freq=128", "eval.episodes=1", "checkpoint_freq=128", *TINY_HP[algo]]
    return main(train_args(algo, out, timesteps, *extra, hp=hp, action_mode=mode))


@pytest.mark.parametrize("algo", ["ppo", "sac", "ppo-shared"])
def test_every_algorithm_trains_end_to_end(algo, tiny, train_args, tmp_path) -> None:
    out = tmp_path / algo
    assert train(algo, out, train_args, 256) == 0
    config = run_config(out)
    assert config["hyperparams"]["checkpoint_freq"] == 128 and config["seed"] == 0
    assert "commit" in config["git"] and config["versions"]["stable_baselines3"]
    logs = importlib.util.find_spec("tensorboard") is not None  # the ecosystem extra has it
    assert config["tensorboard"] is logs and (out / "tb").is_dir() is logs
    result = json.loads((out / "result.json").read_text())
    assert result["timesteps"] >= 256 and result["train_steps_per_s"] > 0
    assert result["env_only_steps_per_s"] > result["train_steps_per_s"]
    evaluations = json.loads((out / "evaluations.json").read_text())
    assert [e["timesteps"] for e in evaluations][:2] == [128, 256]
    checkpoint = open_checkpoint(out)
    assert checkpoint.has("model.zip") and checkpoint.normalization()["obs_rms"]["count"] > 1
    assert checkpoint.has("replay_buffer.pkl") == (algo == "sac")
    mode = config["action_mode"]
    env = TransportEnv(tiny, action_mode=mode)
    policy = make_policy(f"{algo}:{out}", tiny, action_mode=mode)
    metrics = run_episode(env, policy, seed=5).metrics
    assert metrics["steps"] > 0 and np.isfinite(metrics["distance_to_goal_m"])


def _parameters(out):
    return open_checkpoint(out).weights()


def test_ppo_is_deterministic_and_resume_continues(train_args, tmp_path) -> None:
    assert train("ppo", tmp_path / "a", train_args, 256) == 0
    assert train("ppo", tmp_path / "b", train_args, 256) == 0
    a, b = _parameters(tmp_path / "a"), _parameters(tmp_path / "b")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert train("ppo", tmp_path / "a", train_args, 256) == 2  # an existing run is kept
    assert train("ppo", tmp_path / "a", train_args, 512, "--resume") == 0
    result = json.loads((tmp_path / "a" / "result.json").read_text())
    assert result["timesteps"] == 512
    steps = [e["timesteps"] for e in json.loads((tmp_path / "a" / "evaluations.json").read_text())]
    assert steps == sorted(steps) and steps[-1] == 512 and 256 in steps
    assert run_config(tmp_path / "a")["resumed_from"]["timesteps"] == 256
    assert train("ppo", tmp_path / "a", train_args, 512, "--resume", "--seed", "1") == 2


def test_ppo_shared_needs_wheels(train_args, tmp_path, capsys) -> None:
    assert train("ppo-shared", tmp_path / "x", train_args, 64, action_mode="twist") == 2
    assert "wheels" in capsys.readouterr().err


def test_local_observations_match_the_parallel_env() -> None:
    scenario = make_scenario("random", n_robots=3)
    env = parallel_env(scenario)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(5):
        local = local_observations(env.state(), env.scenario)
        expected = np.stack([obs[a] for a in env.possible_agents])
        assert np.allclose(local, expected, atol=1e-4)
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})


def test_hyperparams_merge_and_reject_unknown_keys() -> None:
    merged = hyperparams(
        "ppo", "open", parse_overrides(["algo_kwargs.n_steps=64", "n_envs=2", "eval.episodes=3"])
    )
    assert merged["algo_kwargs"]["n_steps"] == 64 and merged["n_envs"] == 2
    assert merged["eval"]["episodes"] == 3
    assert merged["algo_kwargs"]["gamma"] == DEFAULTS["ppo"]["algo_kwargs"]["gamma"]
    assert hyperparams("bc", "random")["gradient_steps"] != DEFAULTS["bc"]["gradient_steps"]
    with pytest.raises(ValueError, match="did you mean 'n_envs'"):
        hyperparams("ppo", "open", {"n_env": 3})
    with pytest.raises(ValueError, match="eval.every"):
        hyperparams("ppo", "open", {"eval": {"every": 3}})
    with pytest.raises(ValueError, match="unknown algorithm"):
        hyperparams("a2c", "open")
    assert parse_overrides(["a.b=[1, 2]", "c=text"]) == {"a": {"b": [1, 2]}, "c": "text"}


def test_ppo_trains_across_worker_processes(tiny, train_args, tmp_path) -> None:
    """`--processes 2`: two SB3 workers, each with its batch of teams, one model."""
    out = tmp_path / "two"
    assert train("ppo", out, train_args, 256, "--processes", "2") == 0
    config = run_config(out)
    assert config["hyperparams"]["processes"] == 2 and config["hyperparams"]["n_envs"] == 2
    result = json.loads((out / "result.json").read_text())
    assert result["timesteps"] >= 256


def test_processes_need_the_batched_world(tiny, train_args, tmp_path, capsys) -> None:
    hp = ["--hp", "batched=false", "--hp", "processes=2"]
    assert train("ppo", tmp_path / "x", train_args, 256, *hp) == 2
    assert "processes > 1 needs the batched world" in capsys.readouterr().err
