"""PPO started from an imitation policy: `mrcap train --algo ppo --hp init=runs/BC_RUN`.

The PPO actor is the BC (or DAgger) run's network, weights included: the same input view
(`policies.learned.view.LearnerView`: path frame, goal scales, obstacle features), the same
in-network observation normalisation, the same MLP and output layer. PPO adds a fresh critic
and a state-independent log standard deviation (`init_log_std`). A fresh critic's advantages
are noise, so the actor can be held fixed for the first `actor_warmup_steps` while the critic
learns the imitation policy's values (the critic warm-up of Rajeswaran et al. 2018 and of
most "BC then RL" recipes). Observations reach the network as the imitation policy read them,
so `VecNormalize` normalises rewards only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from mrcap_env.errors import UsageError
from mrcap_env.observation.layout import ObservationLayout
from policies.learned.loaders import IMITATION_ALGOS, learner_view, open_checkpoint
from policies.learned.networks import ObservationNormalizer
from policies.learned.view import LearnerView

VIEW_KEYS = ("frame", "inputs", "goal_scales", "obstacle_features")
"""Run-config entries that define what a policy reads (copied from the imitation run)."""
_ACTIVATIONS = (torch.nn.ReLU, torch.nn.Tanh)


def imitation_run(init: str, action_mode: str, layout: ObservationLayout) -> dict[str, Any]:
    """The view of the imitation run `init` (`policies.learned.checkpoint.VIEW_KEYS`, from its
    checkpoint's manifest-checked `policy.json`), checked against the PPO run it starts."""
    try:
        config = open_checkpoint(init).view()
    except FileNotFoundError as error:
        raise UsageError(f"--hp init.run={init}: {error}") from None
    except UsageError as error:
        raise UsageError(f"--hp init.run={init}: {error}") from None
    if config["algo"] not in IMITATION_ALGOS:
        raise UsageError(f"--hp init.run={init}: a {config['algo']!r} run, not bc or dagger")
    if config["action_mode"] != action_mode:
        raise UsageError(
            f"--hp init.run={init}: trained with --action-mode {config['action_mode']}, "
            f"this run has {action_mode}"
        )
    size = learner_view(config, layout).size
    policy = imitation_policy(init)
    if int(np.prod(policy.observation_space.shape)) != size:
        raise UsageError(
            f"--hp init.run={init}: its policy reads {policy.observation_space.shape[0]} inputs, "
            f"this scenario gives {size}"
        )
    return config


def imitation_policy(init: str | Path) -> ActorCriticPolicy:
    """The policy of the imitation run folder `init` (from its safe checkpoint files)."""
    try:
        return open_checkpoint(init).policy()
    except (FileNotFoundError, UsageError) as error:
        raise UsageError(f"--hp init.run={init}: {error}") from None


def policy_kwargs(init: str, source: ActorCriticPolicy, critic: list[int]) -> dict[str, Any]:
    """SB3 `policy_kwargs` giving PPO the actor of run `init` (its loaded policy `source`) and
    a `critic` MLP."""
    extractor = source.features_extractor
    if type(extractor) is not ObservationNormalizer or source.activation_fn not in _ACTIVATIONS:
        raise UsageError(f"--hp init.run={init}: not a network of a BC or DAgger run")
    return {
        "net_arch": {"pi": list(source.net_arch["pi"]), "vf": list(critic)},
        "activation_fn": source.activation_fn,
        "features_extractor_class": ObservationNormalizer,
        "features_extractor_kwargs": {
            "mean": extractor.mean.tolist(),
            "std": extractor.std.tolist(),
        },
        "share_features_extractor": True,
    }


def load_actor(model: BaseAlgorithm, source: ActorCriticPolicy, log_std: float) -> None:
    """Copy the imitation policy `source`'s actor into `model`'s and set its log standard
    deviation."""
    actor = {key: value for key, value in source.state_dict().items() if _is_actor(key)}
    target = model.policy.state_dict()
    for key, value in actor.items():
        if key not in target or target[key].shape != value.shape:
            raise RuntimeError(f"PPO's policy has no actor parameter {key} of shape {value.shape}")
    model.policy.load_state_dict(actor, strict=False)
    with torch.no_grad():
        model.policy.log_std.fill_(log_std)


def _is_actor(key: str) -> bool:
    return key.startswith(("mlp_extractor.policy_net.", "action_net."))


def actor_parameters(policy: ActorCriticPolicy) -> list[torch.nn.Parameter]:
    """The actor's parameters (the MLP, the output layer and the log standard deviation)."""
    return [p for name, p in policy.named_parameters() if _is_actor(name) or name == "log_std"]


class ActorWarmup(BaseCallback):
    """Holds the actor fixed (no gradient) until `steps` env steps, so the critic learns first."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = int(steps)

    def _on_training_start(self) -> None:
        self._set()

    def _on_rollout_end(self) -> None:
        self._set()

    def _on_step(self) -> bool:
        return True

    def _set(self) -> None:
        frozen = self.num_timesteps < self.steps
        for p in actor_parameters(self.model.policy):
            p.requires_grad_(not frozen)


class LearnerViewVecEnv(VecEnvWrapper):
    """Shows a VecEnv through a `LearnerView`: observations become the learner's inputs and
    the learner's outputs become env actions (for the observation they answer)."""

    def __init__(self, venv: VecEnv, view: LearnerView) -> None:
        space = gym.spaces.Box(-np.inf, np.inf, (view.size,), np.float32)
        super().__init__(venv, observation_space=space)
        self.view = view
        self._raw: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        self._raw = self.venv.reset()
        return self.view.observe(self._raw)

    def step_async(self, actions: np.ndarray) -> None:
        assert self._raw is not None, "reset() before step()"
        self.venv.step_async(self.view.action(np.asarray(actions), self._raw))

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = self.view.observe(info["terminal_observation"])
        self._raw = obs
        return self.view.observe(obs), rewards, dones, infos
