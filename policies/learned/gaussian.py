"""The actor-critic of `ppo-vec` (plain torch): running observation normalisation inside the
network, separate actor and critic MLPs, a Gaussian policy with a state-independent log-std.

A checkpoint folder holds the network as `model.safetensors` (tensors only: loading executes
nothing) and its shape and input view as `network.json` (`NetworkConfig`); `load_network` rebuilds
it from those two files, read through the checkpoint's SHA-256 manifest. The view
(`policies.learned.view.LearnerView`: the path frame, appended features) turns the env's
observations into the network's inputs and a path-frame twist back into world axes. Imported only
when such a policy is built or trained (it imports torch)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load
from torch import nn

from mrcap_env.errors import UsageError
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.scenario.config import Scenario
from policies.learned.view import LearnerView, twist_from_path_frame

if TYPE_CHECKING:
    from policies.learned.checkpoint import Checkpoint

WEIGHTS_FILE = "model.safetensors"
NETWORK_FILE = "network.json"
OBS_CLIP = 10.0
"""Normalised observations are clipped to +-this (as `VecNormalize` does)."""
ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}
VIEW_DEFAULTS: dict[str, Any] = {
    "frame": "world",
    "inputs": "all",
    "goal_scales": [],
    "obstacle_features": False,
}
"""`NetworkConfig.view` of a network that reads the observation as the env gives it (and of a
`network.json` written before views were recorded)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class NetworkConfig:
    """Shape of a `GaussianActorCritic`; saved as `network.json` beside the weights.

    Attributes:
        obs_size: Observation size D.
        action_size: Action size A.
        hidden: Hidden layer widths of the actor and of the critic MLP.
        activation: "tanh" or "relu".
        log_std_init: Initial log standard deviation of every action component.
        view: What the network reads: `LearnerView`'s `frame`, `inputs`, `goal_scales` and
            `obstacle_features` (`VIEW_DEFAULTS`: the raw observation); `obs_size` is the
            view's size.
    """

    obs_size: int
    action_size: int
    hidden: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    log_std_init: float = 0.0
    view: dict[str, Any] = dataclasses.field(default_factory=lambda: dict(VIEW_DEFAULTS))

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        if self.obs_size < 1 or self.action_size < 1:
            raise ValueError(f"obs_size={self.obs_size}, action_size={self.action_size}: >= 1")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"hidden={list(self.hidden)}: at least one layer, widths >= 1")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation={self.activation!r}: must be one of {list(ACTIVATIONS)}")
        if not math.isfinite(self.log_std_init):
            raise ValueError(f"log_std_init={self.log_std_init}: must be finite")
        if not isinstance(self.view, dict) or set(self.view) - set(VIEW_DEFAULTS):
            raise ValueError(f"view={self.view!r}: a dict of {list(VIEW_DEFAULTS)}")
        view = {**VIEW_DEFAULTS, **self.view}
        view["goal_scales"] = [float(v) for v in view["goal_scales"]]
        if view["inputs"] != "all" and not isinstance(view["inputs"], str):
            view["inputs"] = list(view["inputs"])
        object.__setattr__(self, "view", view)

    def to_json(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "hidden": list(self.hidden)}

    def learner_view(self, layout: ObservationLayout, action_mode: str) -> LearnerView:
        """The `LearnerView` of `view` on the env's observation layout."""
        view = self.view
        return LearnerView(
            layout,
            action_mode,
            view["frame"],
            view["inputs"],
            tuple(view["goal_scales"]),
            bool(view["obstacle_features"]),
        )

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> NetworkConfig:
        return cls(**data)


class RunningNormalizer(nn.Module):
    """Running mean and variance of (N, D) batches (Chan's parallel update), in float64 buffers.

    `forward(x)` = clip((x - mean) / sqrt(var + eps), +-clip). The statistics are buffers, so
    they are saved with the weights and move with the module.
    """

    def __init__(self, size: int, clip: float = OBS_CLIP, eps: float = 1e-8) -> None:
        super().__init__()
        self.clip, self.eps = clip, eps
        self.register_buffer("mean", torch.zeros(size, dtype=torch.float64))
        self.register_buffer("var", torch.ones(size, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Fold a batch (N, D) into the statistics."""
        x = x.to(torch.float64)
        n = x.shape[0]
        mean, var = x.mean(dim=0), x.var(dim=0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        m2 = self.var * self.count + var * n + delta.square() * self.count * n / total
        self.mean.add_(delta * n / total)  # in place: no Module.__setattr__
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def std(self) -> torch.Tensor:
        return torch.sqrt(self.var + self.eps)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        scaled = (x - self.mean.to(x.dtype)) / self.std().to(x.dtype)
        return scaled.clamp(-self.clip, self.clip)


def gaussian_log_prob(
    mean: torch.Tensor, log_std: torch.Tensor, value: torch.Tensor
) -> torch.Tensor:
    """Log-density of `value` under independent Gaussians N(mean, exp(log_std)^2), summed over
    the last axis: (N, A) -> (N,); `log_std` (A,) or (N, A). See `gaussian_terms`."""
    return gaussian_terms(mean, log_std, value)[0]


def gaussian_terms(
    mean: torch.Tensor, log_std: torch.Tensor, value: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(log-density of `value`, entropy), each summed over the last axis, (N,) for (N, A).

    `Normal(mean, log_std.exp())`'s `log_prob(value).sum(-1)` and `entropy().sum(-1)` op for
    op, from one scale tensor as the distribution holds it, without building the distribution
    (its argument checks and broadcasting): the same bits forward and backward, so runs
    trained with `Normal` repeat exactly.
    """
    scale = log_std.exp().expand_as(mean)
    var = scale**2  # Normal's order of ops, which fixes the order gradients are summed in
    log_scale = scale.log()
    log_prob = -((value - mean) ** 2) / (2 * var) - log_scale - _LOG_SQRT_2PI
    entropy = 0.5 + 0.5 * math.log(2 * math.pi) + torch.log(scale)
    return log_prob.sum(-1), entropy.sum(-1)


_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def mlp(sizes: list[int], activation: type[nn.Module], head_gain: float) -> nn.Sequential:
    """Orthogonally initialised MLP (gain sqrt(2) per hidden layer, `head_gain` on the last)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        linear = nn.Linear(a, b)
        last = i == len(sizes) - 2
        nn.init.orthogonal_(linear.weight, head_gain if last else math.sqrt(2))
        nn.init.zeros_(linear.bias)
        layers.append(linear)
        if not last:
            layers.append(activation())
    return nn.Sequential(*layers)


class GaussianActorCritic(nn.Module):
    """pi(a | s) = N(actor(norm(s)), exp(log_std)^2), V(s) = critic(norm(s)).

    The `*_normalized` methods take observations already through `normalizer` (what the
    learner stores); `forward` takes raw observations and returns the mean action.
    """

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        activation = ACTIVATIONS[config.activation]
        hidden = list(config.hidden)
        self.normalizer = RunningNormalizer(config.obs_size)
        self.actor = mlp([config.obs_size, *hidden, config.action_size], activation, 0.01)
        self.critic = mlp([config.obs_size, *hidden, 1], activation, 1.0)
        self.log_std = nn.Parameter(torch.full((config.action_size,), config.log_std_init))

    def value_normalized(self, obs: torch.Tensor) -> torch.Tensor:
        """V for normalised observations (N, D) -> (N,)."""
        return self.critic(obs).squeeze(-1)

    def distribution_normalized(self, obs: torch.Tensor) -> torch.distributions.Normal:
        """The action distribution (independent per component) for normalised observations."""
        mean = self.actor(obs)
        scale = self.log_std.exp().expand_as(mean)
        return torch.distributions.Normal(mean, scale, validate_args=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic action (the Gaussian's mean, unclipped) for raw observations."""
        return self.actor(self.normalizer(obs))


def load_network(read: Callable[[str], bytes], where: Path) -> GaussianActorCritic:
    """The network of a checkpoint (`network.json` + `model.safetensors`), its files' bytes
    from `read` (a manifest's checked reader); `where` names the folder in errors."""
    return read_network(read, where, NetworkConfig, GaussianActorCritic)


def read_network(
    read: Callable[[str], bytes], where: Path, config_type: Any, network_type: Any
) -> Any:
    """`network_type(config_type.from_json(network.json))` with the weights of
    `model.safetensors`, in eval mode: what every torch learner's checkpoint holds.

    Raises:
        UsageError: A file that is not valid JSON, a network config or a safetensors file.
    """
    try:
        config = config_type.from_json(json.loads(read(NETWORK_FILE)))
    except (UnicodeDecodeError, ValueError, TypeError, KeyError, RecursionError) as error:
        raise UsageError(f"{where / NETWORK_FILE}: not a network config: {error}") from None
    network = network_type(config)
    try:
        network.load_state_dict(load(read(WEIGHTS_FILE)))
    except (SafetensorError, RuntimeError) as error:
        text = " ".join(str(error).split())[:200]
        raise UsageError(f"{where / WEIGHTS_FILE}: not this network's weights: {text}") from None
    network.eval()
    return network


def load_run_policy(
    checkpoint: Checkpoint, algo: str, run: str | Path, scenario: Scenario, action_mode: str
) -> GaussianActor:
    """The policy of a run's checkpoint (with its recorded view), checked against the
    scenario's observation."""
    network = load_network(checkpoint.read, checkpoint.folder)
    layout = ObservationLayout(scenario.n_robots, scenario.n_obstacle_obs)
    try:
        view = network.config.learner_view(layout, action_mode)
    except ValueError as error:
        raise UsageError(f"{checkpoint.folder / NETWORK_FILE}: view: {error}") from None
    expected = view.size
    if network.config.obs_size != expected:
        raise ValueError(
            f"{algo}:{run} takes observations of size {network.config.obs_size}, this scenario "
            f"gives {expected} (n_robots={scenario.n_robots}, "
            f"n_obstacle_obs={scenario.n_obstacle_obs})"
        )
    return GaussianActor(network, view)


class GaussianActor:
    """A `GaussianActorCritic` as a deterministic `Policy`: the mean action, clipped to [-1, 1].

    Args:
        network: The trained network.
        view: What it reads (`LearnerView`: observations into its inputs, its path-frame twist
            back into world axes); None: the env's raw observations.
    """

    def __init__(self, network: GaussianActorCritic, view: LearnerView | None = None) -> None:
        self.network = network
        self.view = None if view is None or view.identity else view
        self.last_info: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        pass

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (B, A) for observations (B, D)."""
        obs = np.asarray(obs, dtype=np.float32)
        inputs = obs if self.view is None else self.view.observe(obs)
        action = self.network(torch.as_tensor(inputs)).clamp(-1.0, 1.0).numpy()
        if self.view is None:
            return action
        return np.clip(env_action(self.view, action, obs), -1.0, 1.0)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.act(np.asarray(obs)[None])[0]


def env_action(view: LearnerView, output: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Network outputs (B, A) for observations (B, D) as env actions (B, A), unclipped: a
    path-frame twist turned into world axes, anything else as it is."""
    if view.frame == "path" and view.action_mode == "twist":
        return twist_from_path_frame(output, obs, view.layout)
    return np.asarray(output, dtype=np.float32)
