"""PPO started from a BC policy (`--hp init.run=`): the same actor, then learning, and errors."""

from __future__ import annotations

import numpy as np
import torch

from mrcap_env.envs.transport import TransportEnv
from policies.catalog import make_policy
from policies.learned.loaders import open_checkpoint, run_config
from training.cli.main import main
from training.experiments.rollout import run_episode

PPO_HP = ["algo_kwargs.n_steps=64", "algo_kwargs.batch_size=64", "algo_kwargs.n_epochs=2"]
PPO_HP += ["n_envs=2", "eval.freq=100000", "eval.episodes=1", "checkpoint_freq=100000"]


def finetune(train_args, out, bc_run, timesteps, *hp, action_mode="twist", algo="ppo"):
    hp = [*PPO_HP, f"init.run={bc_run}", *hp]
    return main(train_args(algo, out, timesteps, hp=hp, action_mode=action_mode))


def _actor(state: dict) -> dict:
    return {k: v for k, v in state.items() if k.startswith(("mlp_extractor.policy_net", "action"))}


def _ppo_state(out) -> dict:
    return open_checkpoint(out).weights()


def _bc_state(out) -> dict:
    return open_checkpoint(out).weights()


def test_a_warmed_up_ppo_acts_as_the_bc_policy_it_starts_from(train_args, bc_run, tiny, tmp_path):
    out = tmp_path / "ppo"
    assert finetune(train_args, out, bc_run, 256, "init.actor_warmup_steps=1000") == 0
    config, bc_config = run_config(out), run_config(bc_run)
    for key in ("frame", "inputs", "goal_scales", "obstacle_features"):
        assert config[key] == bc_config[key]
    assert config["hyperparams"]["normalize"]["norm_obs"] is False
    ppo, bc = _ppo_state(out), _bc_state(bc_run)
    assert _actor(bc) and all(torch.equal(ppo[k], v) for k, v in _actor(bc).items())
    assert torch.allclose(ppo["log_std"], torch.full_like(ppo["log_std"], -1.6))
    env = TransportEnv(tiny, action_mode="twist")
    runs = {
        name: run_episode(env, make_policy(spec, tiny, action_mode="twist"), seed=3)
        for name, spec in (("ppo", f"ppo:{out}"), ("bc", f"bc:{bc_run}"))
    }
    untimed = [{k: v for k, v in r.metrics.items() if k != "wall_time_s"} for r in runs.values()]
    assert untimed[0] == untimed[1] and untimed[0]["steps"] > 0


def test_without_warmup_ppo_moves_the_actor_away_from_bc(train_args, bc_run, tiny, tmp_path):
    out = tmp_path / "ppo"
    assert finetune(train_args, out, bc_run, 256, "algo_kwargs.learning_rate=0.01") == 0
    ppo, bc = _ppo_state(out), _actor(_bc_state(bc_run))
    assert any(not torch.equal(ppo[k], v) for k, v in bc.items())
    env = TransportEnv(tiny, action_mode="twist")
    metrics = run_episode(env, make_policy(f"ppo:{out}", tiny, action_mode="twist"), 3).metrics
    assert metrics["steps"] > 0 and np.isfinite(metrics["distance_to_goal_m"])


def test_bad_init_runs_are_refused_before_training(train_args, bc_run, tmp_path, capsys):
    assert finetune(train_args, tmp_path / "a", bc_run, 64, action_mode="wheels") == 2
    assert "twist" in capsys.readouterr().err
    assert finetune(train_args, tmp_path / "b", tmp_path / "nowhere", 64) == 2
    assert "not found" in capsys.readouterr().err
    hp = [*PPO_HP, "init=runs/bc"]
    assert main(train_args("ppo", tmp_path / "c", 64, hp=hp)) == 2
    assert "init.run=FOLDER" in capsys.readouterr().err
    assert finetune(train_args, tmp_path / "d", bc_run, 64, algo="ppo-shared") == 2
    assert "not ppo-shared" in capsys.readouterr().err
    assert not any((tmp_path / name).exists() for name in "abcd")
    ppo = tmp_path / "ppo"
    assert finetune(train_args, ppo, bc_run, 64, "init.actor_warmup_steps=1000") == 0
    assert finetune(train_args, tmp_path / "e", ppo, 64) == 2
    assert "not bc or dagger" in capsys.readouterr().err
