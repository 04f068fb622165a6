"""`mrcap train --algo bc|dagger`: data, training, checkpoints and `--resume` in a run folder.

* **bc**: the demonstrations are `--demos FOLDER` if given, else collected into the run folder
  (`demos/`): expert episodes (the continuous-mode `fg`, with the `noise_*` exploration of
  the hyperparameters) from `run_seeds(DEMO_SEED, seed)` on, until `--timesteps` env
  steps are gathered. Then `gradient_steps` BC steps, checkpointed every `checkpoint_freq`.
* **dagger**: round 0 rolls out the expert (full episodes, the `noise_*` exploration) for
  `expert_steps` env steps and trains `expert_gradient_steps`; each of the `rounds` learner
  rounds rolls out the learner (episodes capped at `max_episode_steps`) for the rest of
  `--timesteps` split evenly, labels it and trains `gradient_steps` more on everything. The
  rollouts of each round are saved (`data/round_NN/`) and a checkpoint follows every round.
  `--resume` reloads the rounds done and goes on.
"""

from __future__ import annotations

import io
import json
import pickle
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from tqdm import tqdm

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.errors import UsageError
from mrcap_env.protocol import DEMO_SEED, ROLLOUT_SEED, run_seeds
from policies.learned.loaders import TorchActor
from policies.learned.view import LearnerView
from training.learning.collection import CollectSpec, Noise, collect
from training.learning.demos import Demonstrations
from training.learning.evaluation import evaluate_on_seeds
from training.learning.imitation import BCTrainer, RolloutSpec, gather, learner_arrays, new_policy
from training.learning.runs import RunFolder, run_scenario

TRAINER = "trainer.pt"
"""The trainer's state (optimizer, sampler, steps) for `--resume`: tensors and plain values."""
STATE = "state.json"


def _policy_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    return {
        "net_arch": hp["net_arch"],
        "activation": hp["activation"],
        "learning_rate": hp["learning_rate"],
    }


def _trainer(policy: ActorCriticPolicy, hp: dict[str, Any], total: int, seed: int) -> BCTrainer:
    return BCTrainer(
        policy,
        total_steps=total,
        learning_rate=hp["learning_rate"],
        batch_size=hp["batch_size"],
        weight_decay=hp["weight_decay"],
        final_lr_fraction=hp["final_lr_fraction"],
        seed=seed,
    )


def _save(
    run: RunFolder,
    config: dict[str, Any],
    policy: ActorCriticPolicy,
    trainer: BCTrainer,
    step: int,
    state: dict[str, Any],
) -> Path:
    """A checkpoint: the policy's safe files, the trainer's tensors (`trainer.pt`, read back
    with `weights_only=True`) and `state.json`, then the manifest."""
    folder = run.new_checkpoint(step)
    run.write_policy(folder, policy, config)
    buffer = io.BytesIO()
    torch.save(trainer.state_dict(), buffer)
    run.write_bytes(folder, TRAINER, buffer.getvalue())
    run.write_bytes(folder, STATE, json.dumps(state).encode())
    run.commit_checkpoint(folder, step)
    return folder


def _load(
    run: RunFolder, folder: Path, trainer_factory: Any
) -> tuple[ActorCriticPolicy, BCTrainer, dict]:
    """The policy, trainer and state of a checkpoint, each file checked by its manifest."""
    checkpoint = run.checkpoint(folder)
    policy = checkpoint.policy()
    trainer = trainer_factory(policy)
    data = checkpoint.read(TRAINER)
    try:
        trainer.load_state_dict(torch.load(io.BytesIO(data), weights_only=True))
    except pickle.UnpicklingError:
        raise UsageError(f"{folder / TRAINER}: holds objects other than tensors and plain "
                         "values; refused unread") from None  # fmt: skip
    except (RuntimeError, KeyError, TypeError, ValueError) as error:
        text = " ".join(str(error).split())[:200]
        raise UsageError(f"{folder / TRAINER}: not a trainer state: {text}") from None
    text = checkpoint.read(STATE)
    try:
        state = json.loads(text)
    except (UnicodeDecodeError, ValueError):
        raise UsageError(f"{folder / STATE}: not valid JSON") from None
    return policy, trainer, state


def learner_view(config: dict[str, Any], env: TransportEnv) -> LearnerView:
    hp = config["hyperparams"]
    return LearnerView(
        env.layout,
        config["action_mode"],
        hp["frame"],
        hp["inputs"],
        tuple(hp["goal_scales"]),
        hp["obstacle_features"],
    )


def _actor(policy: ActorCriticPolicy, config: dict[str, Any], env: TransportEnv) -> TorchActor:
    return TorchActor(policy, view=learner_view(config, env))


def _final(
    run: RunFolder,
    config: dict[str, Any],
    policy: ActorCriticPolicy,
    env: TransportEnv,
    folder: Path,
) -> dict[str, Any]:
    hp = config["hyperparams"]["eval"]
    started = time.perf_counter()
    summary = evaluate_on_seeds(config, _actor(policy, config, env), hp["seed"], hp["episodes"])
    return {
        "checkpoint": str(folder.relative_to(run.path)),
        "final_eval": summary,
        "final_eval_time_s": time.perf_counter() - started,
    }


def _periodic_eval(
    run: RunFolder,
    config: dict[str, Any],
    policy: ActorCriticPolicy,
    env: TransportEnv,
    step: int,
    loss: float,
) -> None:
    """Every `eval.freq` gradient steps (BC) or rounds (DAgger): evaluate, log to
    `evaluations.json` (0: only the final evaluation)."""
    hp = config["hyperparams"]["eval"]
    if not hp["freq"] or step % hp["freq"]:
        return
    summary = evaluate_on_seeds(config, _actor(policy, config, env), hp["seed"], hp["episodes"])
    run.write_evaluations([*run.read_evaluations(), {"step": step, "loss": loss, **summary}])


def load_demonstrations(source: str) -> Demonstrations:
    """The demonstrations of `--demos`: a folder of `mrcap collect`, or ``minari:DATASET_ID``."""
    if source.startswith("minari:"):  # a Minari dataset (`mrcap collect --format minari`)
        from training.learning.minari_export import PREFIX, read_minari

        return read_minari(source[len(PREFIX) :])
    return Demonstrations.load(source)


def bc_demonstrations(run: RunFolder, config: dict[str, Any], progress: bool) -> Demonstrations:
    """The run's training data: `--demos`, the run's own `demos/`, or a fresh collection."""
    if config.get("demos"):
        return load_demonstrations(str(config["demos"]))
    own = run.path / "demos"
    if (own / "demos.npz").exists():
        return Demonstrations.load(own)
    hp = config["hyperparams"]
    noise = Noise(std=tuple(hp["noise_std"]), correlation=tuple(hp["noise_correlation"]))
    spec = CollectSpec(
        scenario=config["scenario"],
        policy="fg",
        action_mode=config["action_mode"],
        mode="continuous",
        noise=noise,
        overrides=tuple((config.get("overrides") or {}).items()),
        batch=int(hp.get("batch", 1)),
    )
    demos = collect(
        spec,
        run_seeds(DEMO_SEED, config["seed"]),
        workers=hp["workers"],
        budget_steps=int(config["timesteps"]),
        progress=progress,
    )
    demos.save(own)
    return demos


def run_bc(
    run: RunFolder, config: dict[str, Any], *, resume: bool, progress: bool = True
) -> dict[str, Any]:
    """Behaviour cloning in a run folder; returns the result record."""
    hp = config["hyperparams"]
    started = time.perf_counter()
    demos = bc_demonstrations(run, config, progress)
    data_time = time.perf_counter() - started
    env = TransportEnv(run_scenario(config), action_mode=config["action_mode"])
    obs, actions = learner_arrays(demos, learner_view(config, env))
    total = int(hp["gradient_steps"])

    def factory(policy: ActorCriticPolicy) -> BCTrainer:
        return _trainer(policy, hp, total, config["seed"])

    latest = run.latest_checkpoint() if resume else None
    if latest:
        policy, trainer, _ = _load(run, latest[0], factory)
    else:
        torch.manual_seed(config["seed"])
        policy = new_policy(obs, env, **_policy_kwargs(hp))
        trainer = factory(policy)
    fit_started = time.perf_counter()
    every = int(hp["checkpoint_freq"]) or total
    bar = tqdm(total=total, initial=trainer.steps, unit="grad", desc="bc", disable=not progress)
    folder = latest[0] if latest else None
    losses = []
    while trainer.steps < total:
        chunk = min(every - trainer.steps % every, total - trainer.steps)
        losses.append(trainer.fit(obs, actions, chunk))
        bar.update(chunk)
        bar.set_postfix(loss=f"{losses[-1]:.2e}")
        folder = _save(run, config, policy, trainer, trainer.steps,
                       {"gradient_steps": trainer.steps})  # fmt: skip
        _periodic_eval(run, config, policy, env, trainer.steps, losses[-1])
    bar.close()
    if folder is None:
        folder = _save(run, config, policy, trainer, trainer.steps,
                       {"gradient_steps": trainer.steps})  # fmt: skip
    fit_time = time.perf_counter() - fit_started
    result = _final(run, config, policy, env, folder)
    result.update(
        demo_steps=demos.n_steps,
        demo_episodes=demos.n_episodes,
        demo_success_rate=float(np.mean(demos.episode_success)),
        data_time_s=data_time,
        fit_time_s=fit_time,
        gradient_steps=trainer.steps,
        final_loss=losses[-1] if losses else None,
        training_wall_time_s=data_time + fit_time,
    )
    return result


def dagger_schedule(hp: dict[str, Any], budget: int) -> tuple[list[int], list[int]]:
    """Env steps and gradient steps of each DAgger round (round 0 first); raises on a budget
    or hyperparameters that leave a round empty."""
    rounds = int(hp["rounds"])
    expert = budget // (rounds + 1) if hp["expert_steps"] is None else int(hp["expert_steps"])
    if rounds < 0 or not 0 < expert <= budget or (rounds and expert == budget):
        raise ValueError(
            f"dagger: rounds={rounds}, expert_steps={expert} must leave env steps for every "
            f"round in --timesteps={budget}"
        )
    if hp["takeover"] is not None and not hp["takeover"] >= 0:
        raise ValueError(f"dagger: takeover={hp['takeover']!r} must be >= 0 or null")
    per_round = int(np.ceil((budget - expert) / max(rounds, 1)))
    grads = int(hp["expert_gradient_steps"] or hp["gradient_steps"])
    return [expert] + [per_round] * rounds, [grads] + [int(hp["gradient_steps"])] * rounds


def run_dagger(
    run: RunFolder, config: dict[str, Any], *, resume: bool, progress: bool = True
) -> dict[str, Any]:
    """DAgger in a run folder; returns the result record."""
    hp = config["hyperparams"]
    rounds = int(hp["rounds"])
    steps_of_round, grads_of_round = dagger_schedule(hp, int(config["timesteps"]))
    env = TransportEnv(run_scenario(config), action_mode=config["action_mode"])
    spec = RolloutSpec(
        config["scenario"],
        config["action_mode"],
        hp["frame"],
        hp["inputs"],
        tuple(hp["goal_scales"]),
        hp["obstacle_features"],
        tuple((config.get("overrides") or {}).items()),
        Noise(std=tuple(hp["noise_std"]), correlation=tuple(hp["noise_correlation"])),
        hp["labels"],
        hp["takeover"],
        int(hp.get("batch", 1)),
    )
    total = sum(grads_of_round)
    run_range = run_seeds(ROLLOUT_SEED, config["seed"])
    seeds_used = 0

    def factory(policy: ActorCriticPolicy) -> BCTrainer:
        return _trainer(policy, hp, total, config["seed"])

    latest = run.latest_checkpoint() if resume else None
    parts: list[Demonstrations] = []
    history: list[dict[str, Any]] = []
    policy = trainer = folder = None
    if latest:
        policy, trainer, state = _load(run, latest[0], factory)
        folder, history, seeds_used = latest[0], state["history"], state["seeds_used"]
        parts = [
            Demonstrations.load(run.path / "data" / f"round_{r:02d}") for r in range(len(history))
        ]
    elapsed = sum(h["wall_time_s"] for h in history)
    while len(history) <= rounds:
        r = len(history)
        started = time.perf_counter()
        learner = str(folder) if r > 0 else None  # the checkpoint of the previous round
        seeds = run_range[seeds_used:]
        new = gather(
            spec,
            learner,
            seeds,
            steps_of_round[r],
            workers=hp["workers"],
            max_steps=hp["max_episode_steps"] if r > 0 else None,
            progress=progress,
        )
        seeds_used += new.n_episodes
        new.metadata.update(round=r, acting="expert" if r == 0 else "learner")
        new.save(run.path / "data" / f"round_{r:02d}")
        parts.append(new)
        data = Demonstrations.concatenate(parts, {})
        obs, actions = learner_arrays(data, learner_view(config, env))
        if policy is None:
            torch.manual_seed(config["seed"])
            policy = new_policy(obs, env, **_policy_kwargs(hp))
            trainer = factory(policy)
        rollout_time = time.perf_counter() - started
        with tqdm(
            total=grads_of_round[r], unit="grad", desc=f"round {r}", disable=not progress
        ) as bar:
            loss = trainer.fit(obs, actions, grads_of_round[r], on_step=lambda *_: bar.update())
        record = {
            "round": r,
            "acting": new.metadata["acting"],
            "episodes": new.n_episodes,
            "steps": new.n_steps,
            "rollout_success": float(np.mean(new.episode_success)),
            "expert_share": 1.0
            if r == 0
            else float(np.mean(np.all(new.executed_actions == new.actions, axis=1))),
            "dataset_steps": data.n_steps,
            "loss": loss,
            "rollout_time_s": rollout_time,
            "wall_time_s": time.perf_counter() - started,
        }
        history.append(record)
        elapsed += record["wall_time_s"]
        folder = _save(run, config, policy, trainer, r,
                       {"history": history, "seeds_used": seeds_used})  # fmt: skip
        _periodic_eval(run, config, policy, env, r, loss)
        if progress:
            print(
                f"dagger round {r}: {record['episodes']} episodes ({record['acting']}), "
                f"success {record['rollout_success']:.0%}, expert acting "
                f"{record['expert_share']:.0%}, dataset {data.n_steps} steps, "
                f"loss {loss:.2e}, {record['wall_time_s']:.0f} s"
            )
    result = _final(run, config, policy, env, folder)
    result.update(
        rounds=history, training_wall_time_s=elapsed, dataset_steps=history[-1]["dataset_steps"]
    )
    return result
