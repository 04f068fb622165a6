"""MAPPO and IPPO (`training.learning.team_ppo`): decentralised teams on the batched world."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from mrcap_env.envs.parallel import parallel_env
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.observation.agent import AgentObservationLayout
from policies.catalog import make_policy
from policies.learned.loaders import checkpoint_folder, run_config
from training.cli.main import main
from training.experiments.rollout import run_episode
from training.learning import team_ppo
from training.learning.hyperparams import hyperparams
from training.learning.team_ppo import TeamPPO, team_config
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


def train(algo, out, train_args, timesteps, *extra, hp=(), seed=0):
    hp = [*TINY_HP, *hp]
    return main(train_args(algo, out, timesteps, *extra, hp=hp, action_mode="wheels", seed=seed))


def learner(algo: str, scenario: str = "random-failure", **kwargs) -> TeamPPO:
    args = Args(n_envs=3, n_steps=16, minibatch_size=16, n_epochs=1, hidden=(16,))
    env = TransportVectorEnv(3, scenario, autoreset_mode=args.autoreset, **kwargs)
    config = {"algo": algo, "hyperparams": hyperparams(algo, "random")}
    return TeamPPO(env, args, 1000, 0, team_config(config, env, args))


def test_local_views_rebuilt_from_the_global_observation_match_the_parallel_env() -> None:
    env = parallel_env("random-failure", time_limit=40.0)
    layout = AgentObservationLayout(env.scenario.n_robots, env.scenario.n_obstacle_obs)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    seen_failure = False
    for _ in range(230):  # robot 1 detaches at 20 s
        sc = env.scenario
        rebuilt = layout.from_global(env.state()[None], sc.robot.max_wheel_speed, sc.time_limit)[0]
        for i, agent in enumerate(env.possible_agents):
            if agent in obs:
                np.testing.assert_allclose(rebuilt[i], obs[agent], atol=1e-4)
        seen_failure |= len(env.agents) < env.scenario.n_robots
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    assert seen_failure


@pytest.mark.parametrize("algo", ["mappo", "ippo"])
def test_the_critic_is_central_for_mappo_and_per_robot_for_ippo(algo) -> None:
    team = learner(algo)
    team.update(team.collect())
    values = team.rollout.values
    assert values.shape == ((16, 3) if algo == "mappo" else (16, 3, 4))
    assert team.rollout.critic_inputs.shape[-1] == (0 if algo == "ippo" else 72 + 4)


@pytest.mark.parametrize("algo", ["mappo", "ippo"])
def test_a_truncated_team_bootstraps_from_its_own_final_observation(algo) -> None:
    team = learner(algo, per_team={"time_limit": [0.8, 40.0, 1.2]})
    team.collect()
    r = team.rollout
    ends = [torch.nonzero(r.has_final[:, b])[:, 0].tolist() for b in range(3)]
    assert ends == [[7, 15], [], [11]]  # 8 and 12 steps of 0.1 s, each team on its own
    assert torch.isfinite(r.final_values).all() and (r.final_values[7, 0] != 0).all()


def test_failed_robots_send_nothing_and_leave_the_policy_loss(monkeypatch) -> None:
    team = learner("mappo", time_limit=40.0)
    for _ in range(15):  # 240 steps: past the failure at 20 s
        team.collect()
    r = team.rollout
    dead = ~r.alive
    assert dead.any() and dead[..., 1].all(dim=1).any()  # robot 1, of every team, once failed
    assert (r.actions[dead] == 0).all()
    seen = {}
    real = team_ppo.ppo_loss

    def spy(new_logprob, *args, **kwargs):
        seen["rows"] = seen.get("rows", 0) + new_logprob.shape[0]
        return real(new_logprob, *args, **kwargs)

    monkeypatch.setattr(team_ppo, "ppo_loss", spy)
    team.update(team._value(team.raw_obs))
    assert seen["rows"] == int((r.alive & r.valid[..., None]).sum())


def test_mappo_trains_resumes_and_evaluates(tiny, tiny_set, train_args, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert train("mappo", out, train_args, 256) == 0
    config = run_config(out)
    assert config["algo"] == "mappo" and config["action_mode"] == "wheels"
    network = json.loads((checkpoint_folder(out) / "network.json").read_text())
    assert network["critic"] == "central" and network["n_robots"] == tiny.n_robots
    assert train("mappo", out, train_args, 512, "--resume") == 0
    assert json.loads((out / "result.json").read_text())["timesteps"] == 512

    env = TransportEnv(tiny, action_mode="wheels")
    policy = make_policy(f"mappo:{out}", tiny, action_mode="wheels")
    assert run_episode(env, policy, 3).metrics["steps"] > 0
    capsys.readouterr()
    argv = ["evaluate", "--policy", f"mappo:{out}", "--scenario", "open", *tiny_set]
    assert main([*argv, "--episodes", "1", "--quiet"]) == 0
    assert main([*argv, "--set", "n_robots=3", "--episodes", "1", "--quiet"]) == 2
    assert "trained for n_robots=2" in capsys.readouterr().err


def test_each_robot_acting_alone_gives_the_team_action(tiny, train_args, tmp_path) -> None:
    out = tmp_path / "run"
    assert train("ippo", out, train_args, 128) == 0
    policy = make_policy(f"ippo:{out}", tiny, action_mode="wheels")
    env = parallel_env(tiny)
    local, _ = env.reset(seed=5)
    for _ in range(20):
        joint = policy(env.state()).reshape(-1, 2)
        alone = policy.agent_actions(local)  # one forward pass per robot, on what it sees
        for i, agent in enumerate(env.possible_agents):
            np.testing.assert_allclose(alone[agent], joint[i], atol=1e-5)
        local, *_ = env.step(alone)


def test_team_runs_are_deterministic_given_the_seed(train_args, tmp_path) -> None:
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        assert train("ippo", tmp_path / name, train_args, 128, seed=seed) == 0
    a, b, c = (load_file(checkpoint_folder(tmp_path / n) / "model.safetensors") for n in "abc")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(a["actor.0.weight"], c["actor.0.weight"])


def test_a_team_learner_refuses_twist_actions(train_args, tmp_path, capsys) -> None:
    argv = train_args("mappo", tmp_path / "run", 128, action_mode="twist")
    assert main(argv) == 2
    assert "use --action-mode wheels" in capsys.readouterr().err
