"""`ppo-vec`: GAE, the rollout's autoreset handling, the run folder, determinism, NaN stops."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.presets import make_scenario
from policies.catalog import make_policy
from policies.learned.checkpoint import Checkpoint
from policies.learned.gaussian import RunningNormalizer, load_network
from policies.learned.loaders import checkpoint_folder, run_config, spec_action_mode
from training.cli.main import main
from training.experiments.rollout import run_episode
from training.learning import vector_ppo
from training.learning.hyperparams import hyperparams
from training.learning.ppo_rollout import Rollout, gae
from training.learning.vector_ppo import VectorPPO, make_env
from training.learning.vector_ppo_args import Args

TINY_HP = [
    "n_envs=4",
    "n_steps=32",
    "minibatch_size=64",
    "n_epochs=2",
    "hidden=[32,32]",
    "eval.freq=128",
    "eval.episodes=1",
    "checkpoint_freq=128",
]
"""Two iterations of 4 teams x 32 steps per 256 env steps."""


def train(out, train_args, timesteps, *extra, hp=(), seed=0):
    return main(train_args("ppo-vec", out, timesteps, *extra, hp=[*TINY_HP, *hp], seed=seed))


def weights(out):
    return load_file(checkpoint_folder(out) / "model.safetensors")


# GAE and the rollout -------------------------------------------------------------------------


def test_gae_matches_a_hand_computed_rollout_with_a_termination_and_a_truncation() -> None:
    """Team 0 terminates at t = 1, team 1 is truncated at t = 0 (final obs value 4)."""
    rollout = Rollout.empty(3, 2, obs_size=1, action_size=1)
    rollout.rewards[:] = torch.tensor([[1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
    rollout.values[:] = torch.tensor([[0.5, 1.0], [1.0, 2.0], [1.5, 3.0]])
    rollout.terminated[1, 0] = 1.0
    rollout.dones[1, 0] = rollout.dones[0, 1] = 1.0
    rollout.final_values[0, 1], rollout.has_final[0, 1] = 4.0, True
    next_values = rollout.next_values(torch.tensor([2.0, 0.0]))
    assert next_values.tolist() == [[1.0, 4.0], [1.5, 3.0], [2.0, 0.0]]
    advantages, returns = gae(
        rollout.rewards, rollout.values, next_values, rollout.terminated, rollout.dones, 0.9, 0.8
    )
    # Team 0: deltas 1 + 0.9 * 1 - 0.5, 2 - 1 (terminated: no bootstrap), 3 + 0.9 * 2 - 1.5;
    # the termination cuts the trace, so A_1 = delta_1 and A_0 = delta_0 + 0.72 A_1.
    # Team 1: deltas 1 + 0.9 * 4 - 1 (the final obs' value), 0 + 0.9 * 3 - 2, 1 + 0 - 3;
    # A_0 = delta_0 (the truncation cuts the trace), A_1 = delta_1 + 0.72 A_2.
    expected = torch.tensor([[2.12, 3.6], [1.0, 0.7 - 0.72 * 2.0], [3.3, -2.0]])
    assert torch.allclose(advantages, expected, atol=1e-6)
    assert torch.allclose(returns, expected + rollout.values, atol=1e-6)


def test_flat_drops_the_reset_steps_of_next_step_autoreset() -> None:
    rollout = Rollout.empty(2, 3, obs_size=2, action_size=1)
    rollout.valid[:] = True
    rollout.valid[1, 2] = False
    rollout.values[:] = torch.arange(6.0).reshape(2, 3)
    batch = rollout.flat(torch.zeros(2, 3), torch.zeros(2, 3))
    assert batch["values"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert batch["obs"].shape == (5, 2)


@pytest.mark.parametrize("autoreset", ["next_step", "same_step"])
def test_rollout_marks_episode_ends_for_the_autoreset_mode(autoreset, tiny_overrides) -> None:
    """Episodes of 1 s (10 steps) end inside a 32-step rollout: with next-step autoreset the
    step after each end is masked out, with same-step autoreset every step is a transition and
    truncated ones bootstrap from their final observation's value."""
    args = Args(n_envs=3, n_steps=32, minibatch_size=16, hidden=(8,), autoreset=autoreset)
    config = {"scenario": "open", "overrides": {**dict(tiny_overrides), "time_limit": 1.0},
              "hyperparams": {"env_kwargs": {}}, "action_mode": "twist"}  # fmt: skip
    learner = VectorPPO(make_env(config, args), args, total_timesteps=10_000, seed=0)
    learner.collect()
    r = learner.rollout
    dones = r.dones.bool()
    assert dones.sum() >= 6 and not r.terminated.any()  # time limits only
    if autoreset == "next_step":
        assert torch.equal(r.valid[1:], ~dones[:-1]) and r.valid[0].all()
        assert not r.has_final.any()
    else:
        assert r.valid.all() and torch.equal(r.has_final, dones)
        assert torch.isfinite(r.final_values[dones]).all() and (r.final_values[dones] != 0).all()
    learner.update(learner._value(learner.obs.numpy()))
    assert learner.iteration == 1


def test_running_normalizer_matches_the_batch_statistics() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, size=(300, 4)) * np.array([1.0, 10.0, 0.1, 1.0])
    normalizer = RunningNormalizer(4)
    for chunk in np.split(data, [7, 100, 101, 250]):
        normalizer.update(torch.as_tensor(chunk))
    assert np.allclose(normalizer.mean.numpy(), data.mean(axis=0), rtol=1e-5)
    assert np.allclose(normalizer.var.numpy(), data.var(axis=0), rtol=1e-4)
    scaled = normalizer(torch.as_tensor(data, dtype=torch.float32)).numpy()
    assert np.allclose(scaled.mean(axis=0), 0.0, atol=1e-4)


def test_args_validate_and_hyperparams_name_the_field() -> None:
    assert Args.from_hyperparams(hyperparams("ppo-vec", "open")) == Args()
    with pytest.raises(ValueError, match="minibatch_size=0"):
        Args(minibatch_size=0)
    with pytest.raises(ValueError, match="autoreset='later'"):
        Args(autoreset="later")
    with pytest.raises(ValueError, match="did you mean 'learning_rate'"):
        hyperparams("ppo-vec", "open", {"learning_rat": 1e-3})


# The run folder ------------------------------------------------------------------------------


def test_ppo_vec_trains_resumes_and_evaluates(tiny, tiny_set, train_args, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert train(out, train_args, 256) == 0
    config = run_config(out)
    assert config["algo"] == "ppo-vec" and config["seed"] == 0 and "commit" in config["git"]
    assert config["hyperparams"]["n_steps"] == 32 and config["hyperparams"]["hidden"] == [32, 32]
    result = json.loads((out / "result.json").read_text())
    assert result["timesteps"] == 256 and result["env_only_steps_per_s"] > 0
    assert result["train_steps_per_s"] < result["env_only_steps_per_s"]
    assert [e["timesteps"] for e in json.loads((out / "evaluations.json").read_text())] == [
        128,
        256,
    ]
    folder = checkpoint_folder(out)
    assert sorted(p.name for p in folder.iterdir()) == [
        "manifest.json", "model.safetensors", "network.json", "optimizer.pt", "trainer.json",
        "trainer.safetensors",
    ]  # fmt: skip
    assert torch.load(folder / "optimizer.pt", weights_only=True)["state"]
    assert load_network(Checkpoint(folder).read, folder).normalizer.count > 256

    assert train(out, train_args, 256) == 2  # an existing run is kept
    assert train(out, train_args, 512, "--resume") == 0
    result = json.loads((out / "result.json").read_text())
    assert result["timesteps"] == 512 and run_config(out)["resumed_from"]["timesteps"] == 256
    steps = [e["timesteps"] for e in json.loads((out / "evaluations.json").read_text())]
    assert steps == [128, 256, 384, 512]

    capsys.readouterr()
    argv = ["evaluate", "--policy", f"ppo-vec:{out}", "--scenario", "open", *tiny_set]
    assert main([*argv, "--action-mode", "twist", "--episodes", "1", "--quiet"]) == 0
    assert "dist. to goal" in capsys.readouterr().out
    assert main([*argv, "--action-mode", "wheels", "--episodes", "1", "--quiet"]) == 2
    env = TransportEnv(tiny, action_mode="twist")
    metrics = run_episode(env, make_policy(f"ppo-vec:{out}", tiny, action_mode="twist"), 3).metrics
    assert metrics["steps"] > 0 and np.isfinite(metrics["distance_to_goal_m"])


def test_ppo_vec_is_deterministic_given_the_seed(train_args, tmp_path) -> None:
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        assert train(tmp_path / name, train_args, 128, seed=seed) == 0
    a, b, c = (weights(tmp_path / name) for name in "abc")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(a["actor.0.weight"], c["actor.0.weight"])


def test_a_nan_loss_stops_the_run_and_keeps_the_last_checkpoint(
    train_args, tmp_path, monkeypatch, capsys
) -> None:
    calls = {"n": 0}
    real = vector_ppo.ppo_loss

    def poisoned(*args, **kwargs):
        loss, stats = real(*args, **kwargs)
        calls["n"] += 1
        return (loss * float("nan") if calls["n"] > 8 else loss), stats  # iteration 3

    monkeypatch.setattr(vector_ppo, "ppo_loss", poisoned)
    out = tmp_path / "nan"
    assert train(out, train_args, 512) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "the loss became nan at iteration 3" in err and "kept the last good checkpoint" in err
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["step"] == 256
    assert not (out / "result.json").exists()
    assert all(torch.isfinite(t).all() for t in weights(out).values())
    monkeypatch.setattr(vector_ppo, "ppo_loss", real)
    assert train(out, train_args, 512, "--resume") == 0


def test_a_huge_learning_rate_stops_before_any_checkpoint(train_args, tmp_path, capsys) -> None:
    out = tmp_path / "inf"
    assert train(out, train_args, 256, hp=["learning_rate=1e30", "anneal_lr=false"]) == 2
    err = capsys.readouterr().err
    assert "became" in err and "no checkpoint" in err
    assert not (out / "checkpoints" / "latest.json").exists()


def test_unknown_algorithms_get_the_closest_name(capsys) -> None:
    with pytest.raises(SystemExit) as raised:
        main(["train", "--algo", "ppo-vect", "--timesteps", "10", "--out", "runs/x"])
    assert raised.value.code == 2
    assert "did you mean 'ppo-vec'" in capsys.readouterr().err


def test_a_damaged_weights_file_is_a_one_line_error(train_args, tmp_path, tiny, capsys) -> None:
    out = tmp_path / "run"
    assert train(out, train_args, 128, hp=["eval.freq=1000000"]) == 0
    path = checkpoint_folder(out) / "model.safetensors"
    path.write_bytes(path.read_bytes()[:-7])
    with pytest.raises(ValueError, match="model.safetensors: its SHA-256 differs"):
        make_policy(f"ppo-vec:{out}", tiny, action_mode="twist")


def test_a_run_of_one_tier_is_refused_on_another(train_args, tmp_path) -> None:
    out = tmp_path / "run"
    assert train(out, train_args, 128, hp=["eval.freq=1000000"]) == 0  # trained on `open`
    with pytest.raises(ValueError, match="trained on tier 'open' .* is of tier 'random'"):
        make_policy(f"ppo-vec:{out}", make_scenario("random-failure"), action_mode="twist")
    assert make_policy(
        f"ppo-vec:{out}", make_scenario("open-noise", n_robots=2), action_mode="twist"
    )


def test_a_path_frame_run_records_its_view_and_evaluates_through_it(
    train_args, tmp_path, tiny
) -> None:
    """`--hp frame=path`: the config and `network.json` hold the view, the network reads the
    view's inputs, and `ppo-vec:RUN` turns its path-frame twist back into world axes."""
    from policies.learned.gaussian import GaussianActor
    from policies.learned.view import twist_from_path_frame

    out = tmp_path / "path"
    hp = ["frame=path", "goal_scales=[0.5]", "eval.freq=1000000"]
    assert train(out, train_args, 128, hp=hp) == 0
    config = run_config(out)
    assert config["frame"] == "path" and config["goal_scales"] == [0.5]
    folder = checkpoint_folder(out)
    recorded = json.loads((folder / "network.json").read_text())["view"]
    assert recorded == {"frame": "path", "inputs": "all", "goal_scales": [0.5],
                        "obstacle_features": False}  # fmt: skip
    env = TransportEnv(tiny, action_mode="twist")
    network = load_network(Checkpoint(folder).read, folder)
    assert network.config.obs_size == env.observation_space.shape[0] + 2
    policy = make_policy(f"ppo-vec:{out}", tiny, action_mode="twist")
    assert isinstance(policy, GaussianActor) and policy.view.frame == "path"
    assert spec_action_mode(f"ppo-vec:{out}") == "twist"  # what the scoreboard checks first
    obs, _ = env.reset(seed=4)
    start, goal = np.array([0.0, 0.0, 2.0]), np.array([1.0, 1.0, 0.0])
    obs = env.layout.build(
        env.state, start, goal, np.zeros((0, 3)), tiny.robot.max_wheel_speed, tiny.time_limit
    )
    with torch.no_grad():
        output = network(torch.as_tensor(policy.view.observe(obs[None]))).clamp(-1, 1).numpy()
    expected = np.clip(twist_from_path_frame(output, obs[None], env.layout), -1, 1)[0]
    np.testing.assert_allclose(policy(obs), expected, atol=1e-6)
    assert not np.allclose(expected[:2], output[0, :2], atol=1e-3)  # the path is at 45 degrees
    assert run_episode(env, policy, 3).metrics["steps"] > 0


def test_a_network_json_without_a_view_reads_the_raw_observation() -> None:
    from policies.learned.gaussian import VIEW_DEFAULTS, NetworkConfig

    config = NetworkConfig.from_json({"obs_size": 5, "action_size": 3, "hidden": [8]})
    assert config.view == VIEW_DEFAULTS
    with pytest.raises(ValueError, match="view="):
        NetworkConfig(obs_size=5, action_size=3, view={"frames": "path"})
