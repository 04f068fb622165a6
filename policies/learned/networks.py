"""Policy networks of the learned agents (torch + Stable-Baselines3; imported only on use).

Imitation learners carry their observation normalisation inside the network
(`ObservationNormalizer`), as the `imitation` library does (its PR #393), so a saved policy is
one file with nothing to keep in step. RL agents use SB3's `VecNormalize`, saved beside them.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

OBS_CLIP = 10.0
"""Normalised observations are clipped to +-this (as `VecNormalize` does)."""


class ObservationNormalizer(BaseFeaturesExtractor):
    """Features = clip((obs - mean) / std, +-`OBS_CLIP`), with fixed statistics in buffers.

    Args:
        observation_space: A flat `Box`.
        mean: (D,) observation mean (default 0).
        std: (D,) observation standard deviation (default 1); entries below 1e-6 become 1
            (constant features).
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        mean: Sequence[float] | None = None,
        std: Sequence[float] | None = None,
    ) -> None:
        size = int(np.prod(observation_space.shape))
        super().__init__(observation_space, features_dim=size)
        mean = np.zeros(size) if mean is None else np.asarray(mean, dtype=np.float64)
        std = np.ones(size) if std is None else np.asarray(std, dtype=np.float64)
        if mean.shape != (size,) or std.shape != (size,):
            raise ValueError(
                f"mean and std must have shape ({size},), got {mean.shape}, {std.shape}"
            )
        std = np.where(std < 1e-6, 1.0, std)
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        flat = observations.flatten(start_dim=1)
        return ((flat - self.mean) / self.std).clamp(-OBS_CLIP, OBS_CLIP)


def imitation_policy(
    observation_space: gym.spaces.Box,
    action_space: gym.spaces.Box,
    *,
    net_arch: Sequence[int] = (256, 256),
    activation: str = "relu",
    mean: np.ndarray | None = None,
    std: np.ndarray | None = None,
    learning_rate: float = 1e-3,
) -> ActorCriticPolicy:
    """An SB3 `ActorCriticPolicy` (PPO's `MlpPolicy`) with in-network normalisation.

    Only the actor is trained by imitation; the critic is a single linear layer kept so the
    policy has PPO's exact structure.
    """
    activations = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}
    if activation not in activations:
        raise ValueError(f"activation={activation!r}: must be one of {sorted(activations)}")
    return ActorCriticPolicy(
        observation_space,
        action_space,
        lr_schedule=lambda _: learning_rate,
        net_arch={"pi": list(net_arch), "vf": []},
        activation_fn=activations[activation],
        features_extractor_class=ObservationNormalizer,
        features_extractor_kwargs={
            "mean": None if mean is None else [float(v) for v in mean],
            "std": None if std is None else [float(v) for v in std],
        },
        share_features_extractor=True,
    )


def mean_action(policy: ActorCriticPolicy, observations: torch.Tensor) -> torch.Tensor:
    """The Gaussian's mean (the deterministic action before clipping), differentiable."""
    return policy.get_distribution(observations).distribution.mean
