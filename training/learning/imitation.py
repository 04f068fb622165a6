"""Behaviour cloning and DAgger on SB3 policy networks, in plain torch.

The `imitation` library pins gymnasium 0.29 and SB3 2.2, which clash with this stack, so both
algorithms are written here:

* **BC** regresses the mean action of an SB3 `ActorCriticPolicy` (PPO's `MlpPolicy`, with the
  observation normalisation inside the network, `policies.learned.networks`) onto the expert's
  actions: minibatch MSE, AdamW, a cosine learning-rate decay. The expert is deterministic, so
  the mean is what matters; the Gaussian's `log_std` is left as it is.
* **DAgger** (Ross, Gordon, Bagnell 2011, with beta = 1 in round 0 and 0 after): round 0 rolls
  out the expert (optionally with DART noise), every later round rolls out the current learner
  and relabels each state it visits with the expert's action for that state, aggregates
  everything and trains on. The labeller is the closed-loop expert replayed on the learner's
  observations (`ShadowLabeler`, the default) or the expert's stateless query
  (`PlannerExpert.label`, `ExpertLabeler`); both act from observations alone. With a
  `takeover` threshold the expert executes its own action wherever the learner's differs by
  more (`TakeoverActor`), so learner rounds stay near the states the expert's labels fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from tqdm import tqdm

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.scenario.config import Scenario
from policies.batch import PerTeam, batch_policy
from policies.expert import PlannerExpert
from policies.learned.checkpoint import Checkpoint
from policies.learned.loaders import OLD_FORMAT, TorchActor
from policies.learned.networks import imitation_policy, mean_action
from policies.learned.view import LearnerView
from training.common.backend import run_tasks
from training.common.scenarios import scenario_from
from training.learning.collection import Noise, record_batch, record_episode
from training.learning.demos import SCHEMA_VERSION, STATUS_NAMES, Demonstrations

_ACTOR_PREFIXES = (
    "features_extractor",
    "pi_features_extractor",
    "mlp_extractor.policy_net",
    "action_net",
)


def new_policy(inputs: np.ndarray, env: TransportEnv, **kwargs: Any) -> ActorCriticPolicy:
    """An imitation policy for learner inputs like `inputs` (T, D'), whose normaliser holds
    their statistics."""
    x = np.asarray(inputs, dtype=np.float64)
    space = gym.spaces.Box(-np.inf, np.inf, (x.shape[1],), np.float32)
    return imitation_policy(
        space, env.action_space, mean=x.mean(axis=0), std=x.std(axis=0), **kwargs
    )


class BCTrainer:
    """Minibatch MSE between the policy's mean action and the expert's action.

    Args:
        policy: The policy to train (in place).
        total_steps: Gradient steps the cosine schedule runs over (to `final_lr_fraction`).
        learning_rate: Peak AdamW learning rate.
        batch_size: Minibatch size.
        weight_decay: AdamW weight decay.
        final_lr_fraction: Learning rate at `total_steps`, as a fraction of the peak.
        seed: Seeds the minibatch sampler.
    """

    def __init__(
        self,
        policy: ActorCriticPolicy,
        *,
        total_steps: int,
        learning_rate: float = 1e-3,
        batch_size: int = 256,
        weight_decay: float = 0.0,
        final_lr_fraction: float = 0.05,
        seed: int = 0,
    ) -> None:
        if total_steps < 1 or batch_size < 1:
            raise ValueError(f"total_steps={total_steps}, batch_size={batch_size}: must be >= 1")
        self.policy = policy
        self.total_steps = total_steps
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.final_lr_fraction = final_lr_fraction
        params = [p for name, p in policy.named_parameters() if name.startswith(_ACTOR_PREFIXES)]
        self.optimizer = torch.optim.AdamW(params, lr=learning_rate, weight_decay=weight_decay)
        self.generator = torch.Generator().manual_seed(seed)
        self.steps = 0

    def lr(self) -> float:
        """The learning rate of the next step (cosine from the peak to the final fraction)."""
        t = min(self.steps / self.total_steps, 1.0)
        f = self.final_lr_fraction
        return self.learning_rate * (f + (1.0 - f) * 0.5 * (1.0 + math.cos(math.pi * t)))

    def fit(
        self,
        observations: np.ndarray,
        actions: np.ndarray,
        gradient_steps: int,
        on_step: Callable[[int, float], None] | None = None,
    ) -> float:
        """Take `gradient_steps` steps on (observations (T, D), actions (T, A)).

        Returns:
            The mean loss over the steps.
        """
        obs = torch.as_tensor(observations, dtype=torch.float32)
        target = torch.as_tensor(np.clip(actions, -1.0, 1.0), dtype=torch.float32)
        n = len(obs)
        if n == 0:
            raise ValueError("fit needs at least one sample")
        self.policy.set_training_mode(True)
        total = 0.0
        for _ in range(gradient_steps):
            index = torch.randint(n, (min(self.batch_size, n),), generator=self.generator)
            loss = torch.mean((mean_action(self.policy, obs[index]) - target[index]) ** 2)
            for group in self.optimizer.param_groups:
                group["lr"] = self.lr()
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            self.steps += 1
            value = loss.item()
            total += value
            if on_step is not None:
                on_step(self.steps, value)
        self.policy.set_training_mode(False)
        return total / max(gradient_steps, 1)

    @torch.no_grad()
    def loss(self, observations: np.ndarray, actions: np.ndarray) -> float:
        """Mean squared error on a dataset (e.g. held-out episodes), no update."""
        self.policy.set_training_mode(False)
        obs = torch.as_tensor(observations, dtype=torch.float32)
        target = torch.as_tensor(np.clip(actions, -1.0, 1.0), dtype=torch.float32)
        errors = [
            torch.sum((mean_action(self.policy, o) - t) ** 2).item()
            for o, t in zip(obs.split(4096), target.split(4096), strict=True)
        ]
        return sum(errors) / max(target.numel(), 1)

    def state_dict(self) -> dict[str, Any]:
        return {
            "optimizer": self.optimizer.state_dict(),
            "generator": self.generator.get_state(),
            "steps": self.steps,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.optimizer.load_state_dict(state["optimizer"])
        self.generator.set_state(state["generator"])
        self.steps = int(state["steps"])


class ExpertLabeler:
    """The expert as a stateless labeller: `labeler(obs) -> action` from the observation alone.

    Wraps `PlannerExpert.label` (continuous mode) and memoises the expert's corridor search
    per layout (start and obstacles, rounded to 1 mm). The search depends only on the layout
    and is about 97 % of a label's cost (about 60 ms of 62 ms on `random`); the planner solve
    that remains takes 1-2 ms.
    """

    def __init__(self, scenario: Scenario, action_mode: str) -> None:
        self.expert = PlannerExpert(scenario, mode="continuous", action_mode=action_mode)
        corridor = getattr(self.expert, "_corridor", None)
        if corridor is not None:  # a private hook of the expert; without it, no cache
            cache: dict[bytes, Any] = {}

            def cached(view: dict[str, np.ndarray]) -> Any:
                obstacles = np.asarray(view["obstacles"], dtype=float).reshape(-1, 3)
                obstacles = obstacles[np.lexsort(obstacles.T[::-1])]
                key = np.round(np.concatenate([view["start"], obstacles.ravel()]), 3).tobytes()
                if key not in cache:
                    if len(cache) > 1024:
                        cache.clear()
                    cache[key] = corridor(view)
                return cache[key]

            self.expert._corridor = cached  # type: ignore[method-assign]
        self.calls = 0

    def reset(self) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.calls += 1
        return self.expert.label(obs)

    def label_episode(self, observations: np.ndarray) -> np.ndarray:
        """Labels (T, A) of an episode's observations (T, D)."""
        return np.stack([self(o) for o in observations]).astype(np.float32)

    def as_policy(self) -> Any:
        """The labeller acting (DAgger's round 0)."""
        return LabelerPolicy(self)


class ShadowLabeler:
    """The closed-loop expert run in the shadow of another policy: its labels of an episode
    are the actions it would send at each visited state, fed the observations in order.

    The continuous-mode expert's action depends on its plan, which it makes from the measured
    centroid at every plan step, and on the time; never on its own past actions. So replaying
    a learner's observations through it gives, at every state, what the expert would command
    if it took over there: the same function BC imitates (`PlannerExpert.__call__`),
    unlike the stateless `label`, which replans at every query and whose position feedback
    then grows over each plan step.
    """

    def __init__(self, scenario: Scenario, action_mode: str) -> None:
        self.expert = PlannerExpert(scenario, mode="continuous", action_mode=action_mode)
        self.calls = 0

    def reset(self) -> None:
        """Start a new episode (the observations that follow are fed in order)."""
        self.expert.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.calls += 1
        return self.expert(obs)

    def label_episode(self, observations: np.ndarray) -> np.ndarray:
        """Labels (T, A) of an episode's observations (T, D), from a fresh expert."""
        self.reset()
        return np.stack([self(o) for o in observations]).astype(np.float32)

    def as_policy(self) -> Any:
        """The expert acting (DAgger's round 0)."""
        return self.expert


LABELERS = {"shadow": ShadowLabeler, "stateless": ExpertLabeler}
"""DAgger's labellers by hyperparameter value (`labels`)."""


class LabelerPolicy:
    """The stateless labeller driven as a policy (DAgger's round 0: the expert acts)."""

    def __init__(self, labeler: ExpertLabeler) -> None:
        self.labeler = labeler
        self.last_info: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.labeler(obs)


class TakeoverActor:
    """The learner acting with the expert beside it, who takes over at every step where their
    actions differ by more than `threshold` (largest component, normalised units).

    An automatic version of HG-DAgger's gate (Kelly et al. 2019): the visited states stay near
    the expert's own, where its labels describe what it would keep doing. `labels` holds the
    expert's action at every step of the episode.
    """

    def __init__(self, learner: Any, labeler: ExpertLabeler | ShadowLabeler, threshold: float):
        self.learner, self.labeler, self.threshold = learner, labeler, float(threshold)
        self.labels: list[np.ndarray] = []
        self.last_info: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        self.learner.reset(seed=seed)
        self.labeler.reset()
        self.labels = []

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        action = np.asarray(self.learner(obs), dtype=np.float32)
        label = np.asarray(self.labeler(obs), dtype=np.float32)
        self.labels.append(label)
        return label if np.max(np.abs(action - label)) > self.threshold else action


def learner_arrays(demos: Demonstrations, view: LearnerView) -> tuple[np.ndarray, np.ndarray]:
    """(inputs, targets) of `demos` as the learner sees them."""
    return view.observe(demos.observations), view.target(demos.actions, demos.observations)


def labelled_rollout(
    env: TransportEnv,
    actor: Any,
    labeler: ExpertLabeler | ShadowLabeler,
    seed: int,
    max_steps: int | None,
    noise: Noise | None = None,
    takeover: float | None = None,
) -> Demonstrations:
    """Roll out `actor` from `seed` (its actions perturbed by `noise`, if given); the stored
    `actions` are the expert's labels of the visited states (`executed_actions`, rewards and
    `episode_success` are the actor's). An `actor` that is the labeller's own policy keeps
    its actions as labels. `takeover`: the expert executes its own action wherever the
    actor's differs by more than this (`TakeoverActor`)."""
    if actor is labeler.as_policy() or isinstance(actor, LabelerPolicy):
        return record_episode(env, actor, seed, max_steps=max_steps, noise=noise)
    if takeover is not None:
        gated = TakeoverActor(actor, labeler, takeover)
        episode = record_episode(env, gated, seed, max_steps=max_steps, noise=noise)
        episode.actions = np.stack(gated.labels)
        return episode
    episode = record_episode(env, actor, seed, max_steps=max_steps, noise=noise)
    episode.actions = labeler.label_episode(episode.observations)
    return episode


@dataclass(frozen=True)
class RolloutSpec:
    """What a DAgger rollout worker needs to build its env and labeller."""

    scenario: str
    action_mode: str
    frame: str
    inputs: str | tuple[str, ...]
    goal_scales: tuple[float, ...] = ()
    obstacle_features: bool = False
    overrides: tuple[tuple[str, Any], ...] = ()
    noise: Noise = Noise()
    """Exploration noise while the expert acts (round 0); the labels stay the expert's own."""
    labels: str = "shadow"
    """`LABELERS` key: the closed-loop expert in the learner's shadow, or the stateless label."""
    takeover: float | None = None
    """Learner rounds: the expert acts where the actions differ by more (`TakeoverActor`)."""
    batch: int = 1
    """Rollouts run this many at a time as the teams of one batched world; 1: the single env."""


_DAGGER: dict[str, Any] = {}


def _init_dagger_worker(spec: RolloutSpec) -> None:
    torch.set_num_threads(1)
    scenario = scenario_from(spec.scenario, dict(spec.overrides))
    _DAGGER.update(
        spec=spec,
        env=TransportEnv(scenario, action_mode=spec.action_mode),
        labeler=LABELERS[spec.labels](scenario, spec.action_mode),
        policy_folder=None,
    )


def _dagger_episode(policy_folder: str | None, seed: int, max_steps: int | None) -> Demonstrations:
    spec: RolloutSpec = _DAGGER["spec"]
    env: TransportEnv = _DAGGER["env"]
    if policy_folder is None:
        actor: Any = _DAGGER["labeler"].as_policy()
    else:
        if _DAGGER["policy_folder"] != policy_folder:
            policy = _checkpoint_policy(policy_folder)
            view = LearnerView(
                env.layout,
                spec.action_mode,
                spec.frame,
                spec.inputs,
                spec.goal_scales,
                spec.obstacle_features,
            )
            _DAGGER["actor"] = TorchActor(policy, view=view)
            _DAGGER["policy_folder"] = policy_folder
        actor = _DAGGER["actor"]
    noise = spec.noise if policy_folder is None else None
    return labelled_rollout(env, actor, _DAGGER["labeler"], seed, max_steps, noise, spec.takeover)


def _dagger_task(_: RolloutSpec, arguments: tuple) -> Demonstrations:
    return _dagger_episode(*arguments)


def _checkpoint_policy(folder: str) -> ActorCriticPolicy:
    """The learner of the checkpoint `folder` (its safe files, checked by its manifest)."""
    return Checkpoint(folder, OLD_FORMAT).policy()


def _learner(policy_folder: str) -> ActorCriticPolicy:
    """The learner saved in `policy_folder` (loaded once per checkpoint in this process)."""
    if _DAGGER.get("batch_policy_folder") != policy_folder:
        policy = _checkpoint_policy(policy_folder)
        _DAGGER["batch_policy"], _DAGGER["batch_policy_folder"] = policy, policy_folder
    return _DAGGER["batch_policy"]


def _dagger_chunk(
    policy_folder: str | None, seeds: tuple[int, ...], max_steps: int | None
) -> list[Demonstrations]:
    """`_dagger_episode` for every seed of `seeds`, as the teams of one batched world."""
    spec: RolloutSpec = _DAGGER["spec"]
    scenario = scenario_from(spec.scenario, dict(spec.overrides))
    if _DAGGER.get("teams") != len(seeds):
        _DAGGER["vector"] = TransportVectorEnv(len(seeds), scenario, action_mode=spec.action_mode)
        _DAGGER["labelers"] = [LABELERS[spec.labels](scenario, spec.action_mode) for _ in seeds]
        _DAGGER["teams"] = len(seeds)
    env, labelers = _DAGGER["vector"], _DAGGER["labelers"]
    if policy_folder is None:  # the expert acts; its actions are the labels
        actors = batch_policy([labeler.as_policy() for labeler in labelers])
        return record_batch(env, actors, seeds, max_steps=max_steps, noise=spec.noise)
    policy = _learner(policy_folder)
    view = LearnerView(env.layout, spec.action_mode, spec.frame, spec.inputs,
                       spec.goal_scales, spec.obstacle_features)  # fmt: skip
    learners = [TorchActor(policy, view=view) for _ in seeds]
    if spec.takeover is not None:
        gated = [
            TakeoverActor(actor, labeler, spec.takeover)
            for actor, labeler in zip(learners, labelers, strict=True)
        ]
        episodes = record_batch(env, PerTeam(gated), seeds, max_steps=max_steps)
        for episode, gate in zip(episodes, gated, strict=True):
            episode.actions = np.stack(gate.labels)
        return episodes
    episodes = record_batch(env, PerTeam(learners), seeds, max_steps=max_steps)
    for episode, labeler in zip(episodes, labelers, strict=True):
        episode.actions = labeler.label_episode(episode.observations)
    return episodes


def _dagger_chunk_task(_: RolloutSpec, arguments: tuple) -> list[Demonstrations]:
    return _dagger_chunk(*arguments)


def gather(
    spec: RolloutSpec,
    policy_folder: str | None,
    seeds: Sequence[int],
    steps: int,
    *,
    max_steps: int | None,
    workers: int,
    progress: bool = True,
) -> Demonstrations:
    """Labelled rollouts on `seeds` (in order) until at least `steps` env steps are gathered.

    `policy_folder` None: the expert (the stateless labeller) acts, as in DAgger's round 0;
    else the learner of that checkpoint folder acts. Episodes run `workers` at a time and are
    kept in seed order up to the first that completes the budget, so the result depends only
    on the arguments.
    """
    parts: list[Demonstrations] = []
    bar = tqdm(
        total=steps,
        unit="step",
        disable=not progress,
        desc="rollouts (expert)" if policy_folder is None else "rollouts (learner)",
    )
    gathered = 0

    def take(part: Demonstrations) -> bool:
        nonlocal gathered
        parts.append(part)
        gathered += part.n_steps
        bar.update(part.n_steps)
        return gathered >= steps

    if workers <= 1:
        _init_dagger_worker(spec)  # this process is the worker
    if spec.batch > 1:
        seeds = list(seeds)
        fn: Any = _dagger_chunk_task
        chunks = [tuple(seeds[i : i + spec.batch]) for i in range(0, len(seeds), spec.batch)]
        arguments = [(policy_folder, chunk, max_steps) for chunk in chunks]
    else:
        fn = _dagger_task
        arguments = [(policy_folder, s, max_steps) for s in seeds]
    tasks = run_tasks(fn, spec, arguments, backend="local", workers=max(workers, 1),
                      initializer=_init_dagger_worker, ordered=True)  # fmt: skip
    try:
        done = False
        for _, result in tasks:
            for part in result if spec.batch > 1 else [result]:
                if take(part):
                    done = True  # later episodes are dropped: the result does not depend on timing
                    break
            if done:
                break
    finally:
        tasks.close()
        bar.close()
    if gathered < steps:
        raise ValueError(f"gather: ran out of seeds after {gathered} of {steps} steps")
    metadata = {
        "schema_version": SCHEMA_VERSION,
        "policy": "fg" if policy_folder is None else "learner",
        "labels": f"fg (continuous, {spec.labels})",
        "takeover": spec.takeover if policy_folder is not None else None,
        "scenario": spec.scenario,
        "overrides": dict(spec.overrides),
        "action_mode": spec.action_mode,
        "seeds": [int(p.episode_seeds[0]) for p in parts],
        "status_names": list(STATUS_NAMES),
    }
    return Demonstrations.concatenate(parts, metadata)
