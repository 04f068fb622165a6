"""BC and DAgger: the trainer, the learner's view, the expert labeller, runs and `--resume`."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.presets import make_scenario
from policies.catalog import make_policy
from policies.expert import PlannerExpert
from policies.learned.loaders import run_config
from policies.learned.networks import imitation_policy
from policies.learned.view import LearnerView, observation_to_path_frame
from training.cli.main import main
from training.experiments.rollout import run_episode
from training.learning import imitation
from training.learning.imitation import BCTrainer, ExpertLabeler


def test_bc_trainer_fits_a_linear_expert() -> None:
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(512, 4)).astype(np.float32)
    weights = rng.normal(size=(4, 2)) * 0.3
    actions = np.tanh(obs @ weights).astype(np.float32)
    space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
    policy = imitation_policy(space, gym.spaces.Box(-1, 1, (2,), np.float32), net_arch=(32,))
    trainer = BCTrainer(policy, total_steps=600, learning_rate=3e-3, batch_size=64)
    before = trainer.loss(obs, actions)
    trainer.fit(obs, actions, 600)
    assert trainer.loss(obs, actions) < 0.05 * before
    assert trainer.steps == 600 and trainer.lr() == pytest.approx(0.05 * 3e-3)


def test_path_frame_is_rotation_invariant() -> None:
    """Rotating the whole task about the goal leaves the path-frame observation unchanged."""
    env = TransportEnv("exp2", action_mode="twist")
    obs, _ = env.reset(seed=0)
    layout = env.layout
    theta = 0.7
    c, s = np.cos(theta), np.sin(theta)
    turned = obs.copy()
    for name in (
        "payload_to_goal",
        "payload_heading",
        "start_to_goal",
        "start_heading",
        "robot_heading",
    ):
        xy = obs[layout.slices[name]].reshape(-1, 2)
        turned[layout.slices[name]] = np.column_stack(
            [c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]]
        ).ravel()
    a = observation_to_path_frame(obs, layout)
    b = observation_to_path_frame(turned, layout)
    assert np.allclose(a, b, atol=1e-5)
    assert np.allclose(layout.get(a, "start_to_goal"), [np.hypot(5.0, 3.0), 0.0], atol=1e-5)
    view = LearnerView(layout, "twist", "path")
    twist = np.array([0.3, -0.2, 0.1], dtype=np.float32)
    assert np.allclose(view.action(view.target(twist[None], obs[None])[0], obs), twist, atol=1e-6)


def test_payload_inputs_and_goal_scales_set_the_input_size() -> None:
    env = TransportEnv("random", action_mode="twist")
    obs, _ = env.reset(seed=1)
    view = LearnerView(env.layout, "twist", "path", "payload", goal_scales=(0.05,))
    n = env.scenario.n_robots
    assert view.size == env.layout.size - 6 * n + 2 == view.observe(obs).shape[0]
    full = LearnerView(env.layout, "twist", "path", goal_scales=(0.05, 0.5), obstacle_features=True)
    k = env.scenario.n_obstacle_obs
    x = full.observe(obs)
    assert full.size == env.layout.size + 4 + 3 * k == x.shape[0]
    gap, unit = x[-3 * k :].reshape(k, 3)[:, 0], x[-3 * k :].reshape(k, 3)[:, 1:]
    present = env.layout.get(obs, "obstacles")[:, 3] > 0.5
    assert np.allclose(np.hypot(*unit[present].T), 1.0) and (unit[~present] == 0).all()
    assert (np.abs(gap) <= 1).all()
    with pytest.raises(ValueError, match="inputs"):
        LearnerView(env.layout, "twist", inputs="robots")
    named = LearnerView(env.layout, "twist", inputs=["payload_to_goal", "time_left"])
    sl = env.layout.slices
    assert np.array_equal(
        named.observe(obs), np.r_[obs[sl["payload_to_goal"]], obs[sl["time_left"]]]
    )
    with pytest.raises(ValueError, match="unknown slices \\['clock'\\]"):
        LearnerView(env.layout, "twist", inputs=["payload_to_goal", "clock"])


def test_cached_labeler_gives_the_experts_label() -> None:
    scenario = make_scenario("random")
    env = TransportEnv(scenario, action_mode="twist")
    obs, _ = env.reset(seed=2)
    labeler = ExpertLabeler(scenario, "twist")
    plain = PlannerExpert(scenario, mode="continuous", action_mode="twist")
    for _ in range(3):
        assert np.allclose(labeler(obs), plain.label(obs), atol=1e-6)
        obs, *_ = env.step(labeler(obs))
    assert labeler.calls == 6


def test_shadow_labels_of_the_experts_own_episode_are_its_actions(tiny) -> None:
    from training.learning.collection import record_episode
    from training.learning.imitation import ShadowLabeler

    env = TransportEnv(tiny, action_mode="twist")
    shadow = ShadowLabeler(tiny, "twist")
    episode = record_episode(env, shadow.as_policy(), seed=3)
    assert np.array_equal(shadow.label_episode(episode.observations), episode.actions)
    stateless = ExpertLabeler(tiny, "twist").label_episode(episode.observations)
    assert not np.allclose(stateless, episode.actions, atol=1e-3)


class _Still:
    """A learner that never moves."""

    def reset(self, seed=None) -> None:
        pass

    def __call__(self, obs):
        return np.zeros(3, dtype=np.float32)


def test_takeover_gate_hands_control_to_the_expert_past_the_threshold(tiny) -> None:
    from training.learning.imitation import ShadowLabeler, labelled_rollout

    env = TransportEnv(tiny, action_mode="twist")
    shadow = ShadowLabeler(tiny, "twist")
    expert = labelled_rollout(env, shadow.as_policy(), shadow, seed=3, max_steps=None)
    gated = labelled_rollout(env, _Still(), shadow, seed=3, max_steps=None, takeover=0.0)
    assert gated.episode_success[0] and gated.n_steps == expert.n_steps
    assert np.array_equal(gated.executed_actions, gated.actions)
    assert np.array_equal(gated.actions, expert.actions)
    never = labelled_rollout(env, _Still(), shadow, seed=3, max_steps=50, takeover=10.0)
    assert not never.executed_actions.any() and np.abs(never.actions).max() > 0.1


@pytest.mark.slow
def test_bc_beats_a_random_policy(bc_run, tiny) -> None:
    config = run_config(bc_run)
    assert config["algo"] == "bc" and config["hyperparams"]["gradient_steps"] == 1500
    env = TransportEnv(tiny, action_mode="twist")
    bc = make_policy(f"bc:{bc_run}", tiny, action_mode="twist")
    seeds = range(500, 504)
    learned = [run_episode(env, bc, s).metrics for s in seeds]
    baseline = make_policy("random", tiny, action_mode="twist")
    random = [run_episode(env, baseline, s).metrics for s in seeds]
    mean = {
        k: np.mean([m["distance_to_goal_m"] for m in v])
        for k, v in (("bc", learned), ("random", random))
    }
    assert mean["bc"] < 0.25 * mean["random"]
    assert sum(m["success"] for m in learned) >= sum(m["success"] for m in random)


@pytest.mark.slow
def test_bc_run_folder(bc_run) -> None:
    result = json.loads((bc_run / "result.json").read_text())
    assert result["gradient_steps"] == 1500 and result["demo_steps"] >= 1500
    folder = bc_run / result["checkpoint"]
    assert {p.name for p in folder.iterdir()} == {
        "policy.safetensors",
        "policy.json",
        "trainer.pt",
        "state.json",
        "manifest.json",
    }
    assert (bc_run / "manifest.json").exists()
    assert (bc_run / "demos" / "demos.npz").exists()
    assert len(list((bc_run / "checkpoints").glob("0*"))) <= 2  # older ones pruned
    with pytest.raises(ValueError, match="trained with action mode 'twist'"):
        make_policy(f"bc:{bc_run}", make_scenario("open"), action_mode="wheels")
    with pytest.raises(ValueError, match="holds a 'bc' run"):
        make_policy(f"dagger:{bc_run}", make_scenario("open"), action_mode="twist")


def _bc_args(train_args, demos, out, *extra):
    hp = ["gradient_steps=300", "checkpoint_freq=100", "eval.episodes=1"]
    return train_args("bc", out, 1, "--demos", str(demos), *extra, hp=hp, seed=3)


def _weights(run):
    from policies.learned.loaders import open_checkpoint

    return open_checkpoint(run).weights()


@pytest.mark.slow
def test_bc_is_deterministic_and_resumes_after_an_interruption(
    bc_run, train_args, tmp_path, monkeypatch
) -> None:
    demos = bc_run / "demos"
    assert main(_bc_args(train_args, demos, tmp_path / "a", "--hp", "eval.freq=300")) == 0
    (evaluation,) = json.loads((tmp_path / "a" / "evaluations.json").read_text())
    assert evaluation["step"] == 300 and evaluation["episodes"] == 1
    assert main(_bc_args(train_args, demos, tmp_path / "b")) == 0
    a, b = _weights(tmp_path / "a"), _weights(tmp_path / "b")
    assert all(torch.equal(a[k], b[k]) for k in a)

    fit = BCTrainer.fit
    calls = []

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return fit(self, *args, **kwargs)

    monkeypatch.setattr(BCTrainer, "fit", interrupted)
    assert main(_bc_args(train_args, demos, tmp_path / "c")) == 130  # "interrupted"
    latest = json.loads((tmp_path / "c" / "checkpoints" / "latest.json").read_text())
    assert latest["step"] == 100 and not (tmp_path / "c" / "result.json").exists()
    assert main(_bc_args(train_args, demos, tmp_path / "c")) == 2  # never overwrites a run
    monkeypatch.setattr(BCTrainer, "fit", fit)
    assert main(_bc_args(train_args, demos, tmp_path / "c", "--resume")) == 0
    result = json.loads((tmp_path / "c" / "result.json").read_text())
    assert result["gradient_steps"] == 300
    c = _weights(tmp_path / "c")
    assert all(torch.equal(a[k], c[k]) for k in a)  # the resumed run is the same run


@pytest.mark.slow
def test_dagger_relabels_learner_rollouts_and_resumes(
    tiny, train_args, tmp_path, monkeypatch
) -> None:
    hp = ["rounds=2", "gradient_steps=200", "workers=1", "eval.episodes=1"]
    args = train_args("dagger", tmp_path / "d", 600, hp=[*hp, "max_episode_steps=150"])
    gather = imitation.gather
    calls = []

    def interrupted(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return gather(*a, **k)

    monkeypatch.setattr("training.learning.imitation_runs.gather", interrupted)
    assert main(args) == 130  # "interrupted"
    monkeypatch.setattr("training.learning.imitation_runs.gather", gather)
    assert main([*args, "--resume"]) == 0
    result = json.loads((tmp_path / "d" / "result.json").read_text())
    rounds = result["rounds"]
    assert [r["acting"] for r in rounds] == ["expert", "learner", "learner"]
    assert rounds[0]["expert_share"] == 1.0
    assert rounds[0]["rollout_success"] == 1.0
    assert rounds[-1]["dataset_steps"] == sum(r["steps"] for r in rounds)
    assert all(r["steps"] >= 200 for r in rounds)
    policy = make_policy(f"dagger:{tmp_path / 'd'}", tiny, action_mode="twist")
    assert policy.view.frame == "path"
    with pytest.raises(ValueError, match="observations of size"):
        make_policy(f"dagger:{tmp_path / 'd'}", make_scenario("open"), action_mode="twist")


@pytest.mark.parametrize("hp", ["expert_steps=600", "expert_steps=0", "takeover=-1"])
def test_dagger_schedule_errors_come_before_the_run_folder(
    train_args, tmp_path, capsys, hp
) -> None:
    out = tmp_path / "d"
    assert main(train_args("dagger", out, 600, hp=["rounds=2", hp])) == 2
    assert hp.split("=")[0] in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("takeover", [None, 0.05])
def test_batched_rollouts_gather_the_single_envs_labelled_episodes(
    bc_run, tiny_overrides, takeover
) -> None:
    """DAgger's rollouts as the teams of a batched world: the single env's episodes and
    labels, for the expert's round and for the learner's (relabelled or with takeover)."""
    from policies.learned.loaders import checkpoint_folder

    policy_file = str(checkpoint_folder(bc_run))
    base = {"scenario": "open", "action_mode": "twist", "frame": "path", "inputs": "all",
            "goal_scales": (0.05, 0.5), "overrides": tiny_overrides,
            "takeover": takeover}  # fmt: skip
    for acting in (None, policy_file):
        parts = []
        for batch in (1, 2):
            spec = imitation.RolloutSpec(**base, batch=batch)
            imitation._DAGGER.clear()
            parts.append(
                imitation.gather(
                    spec, acting, [3, 4, 5], 200, max_steps=80, workers=1, progress=False
                )
            )
        single, batched = parts
        assert batched.n_episodes == single.n_episodes == 3
        assert np.array_equal(batched.episode_lengths, single.episode_lengths)
        np.testing.assert_allclose(batched.observations, single.observations, atol=1e-4)
        np.testing.assert_allclose(batched.actions, single.actions, atol=1e-4)
        np.testing.assert_allclose(batched.executed_actions, single.executed_actions, atol=1e-4)
