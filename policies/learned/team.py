"""The decentralised team of `mappo` and `ippo` (plain torch): one actor shared by every robot,
reading its own local observation, and a critic that is centralised (MAPPO: the team's global
observation) or local (IPPO: each robot's own observation).

At execution only the actor runs, once per robot, on what that robot sees (the multi-agent
env's observation, `AgentObservationLayout`); nothing passes between robots. On the
centralised env `TeamActor` rebuilds each robot's view from the global observation
(`AgentObservationLayout.from_global`). A checkpoint holds `model.safetensors` (tensors only)
and `network.json` (`TeamConfig`), as `policies.learned.gaussian` does for `ppo-vec`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import nn

from mrcap_env.observation.agent import AgentObservationLayout
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.scenario.config import Scenario
from policies.learned.gaussian import (
    ACTIVATIONS,
    RunningNormalizer,
    mlp,
    read_network,
)
from policies.learned.view import LearnerView

if TYPE_CHECKING:
    from policies.learned.checkpoint import Checkpoint

CRITICS = ("central", "local")
"""`TeamConfig.critic`: MAPPO's centralised critic or IPPO's per-robot one."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class TeamConfig:
    """Shape of a `TeamActorCritic`; saved as `network.json` beside the weights.

    Attributes:
        n_robots: Robots I of the team the network was built for.
        n_obstacles: Obstacle slots K of the observations.
        critic: "central" (V of the team's global observation) or "local" (V of each robot's).
        hidden: Hidden layer widths of the actor and of the critic.
        activation: "tanh" or "relu".
        log_std_init: Initial log standard deviation of each wheel action.
        goal_scales: The actor also reads tanh(payload_to_goal / s) for each scale s [m].
        critic_frame: The centralised critic reads the global observation in "world" axes or
            in the "path" frame (`policies.learned.view`).
    """

    n_robots: int
    n_obstacles: int
    critic: str = "central"
    hidden: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    log_std_init: float = 0.0
    goal_scales: tuple[float, ...] = ()
    critic_frame: str = "world"

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        object.__setattr__(self, "goal_scales", tuple(float(s) for s in self.goal_scales))
        if self.n_robots < 2 or self.n_obstacles < 0:
            raise ValueError(f"n_robots={self.n_robots} (>= 2), n_obstacles={self.n_obstacles}")
        if self.critic not in CRITICS:
            raise ValueError(f"critic={self.critic!r}: must be one of {list(CRITICS)}")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"hidden={list(self.hidden)}: at least one layer, widths >= 1")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation={self.activation!r}: must be one of {list(ACTIVATIONS)}")
        if not math.isfinite(self.log_std_init):
            raise ValueError(f"log_std_init={self.log_std_init}: must be finite")
        if any(not (math.isfinite(s) and s > 0) for s in self.goal_scales):
            raise ValueError(f"goal_scales={list(self.goal_scales)}: each must be > 0 [m]")
        if self.critic_frame not in ("world", "path"):
            raise ValueError(f"critic_frame={self.critic_frame!r}: must be 'world' or 'path'")

    @property
    def local_layout(self) -> AgentObservationLayout:
        return AgentObservationLayout(self.n_robots, self.n_obstacles)

    @property
    def global_view(self) -> LearnerView:
        """What the centralised critic reads of the global observation."""
        layout = ObservationLayout(self.n_robots, self.n_obstacles)
        return LearnerView(layout, "wheels", self.critic_frame, goal_scales=self.goal_scales)

    @property
    def actor_size(self) -> int:
        return self.local_layout.size + 2 * len(self.goal_scales)

    @property
    def critic_size(self) -> int:
        return self.global_view.size if self.critic == "central" else self.actor_size

    def to_json(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        return {**data, "hidden": list(self.hidden), "goal_scales": list(self.goal_scales)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TeamConfig:
        return cls(**data)


def actor_inputs(local: np.ndarray, config: TeamConfig) -> np.ndarray:
    """Local observations (..., D_local) -> the actor's inputs (..., `actor_size`) float32."""
    local = np.asarray(local, dtype=np.float32)
    if not config.goal_scales:
        return local
    offset = config.local_layout.get(local, "payload_to_goal")
    extra = [np.tanh(offset / scale) for scale in config.goal_scales]
    return np.concatenate([local, *extra], axis=-1).astype(np.float32)


class TeamActorCritic(nn.Module):
    """pi(a_i | o_i) = N(actor(norm(o_i)), exp(log_std)^2) for each robot i; V(s) of the
    team's global observation s (central) or V(o_i) of each robot's own (local).

    The `*_normalized` methods take inputs already through their normaliser (what the learner
    stores); `forward` takes raw actor inputs (N, `actor_size`) and returns mean wheel actions.
    """

    def __init__(self, config: TeamConfig) -> None:
        super().__init__()
        self.config = config
        activation = ACTIVATIONS[config.activation]
        hidden = list(config.hidden)
        self.actor_normalizer = RunningNormalizer(config.actor_size)
        self.actor = mlp([config.actor_size, *hidden, 2], activation, 0.01)
        self.log_std = nn.Parameter(torch.full((2,), config.log_std_init))
        self.critic_normalizer = RunningNormalizer(config.critic_size)
        self.critic = mlp([config.critic_size, *hidden, 1], activation, 1.0)

    def value_normalized(self, inputs: torch.Tensor) -> torch.Tensor:
        """V for normalised critic inputs (..., `critic_size`) -> (...)."""
        return self.critic(inputs).squeeze(-1)

    def distribution_normalized(self, inputs: torch.Tensor) -> torch.distributions.Normal:
        """Each robot's wheel-action distribution for normalised actor inputs (..., D)."""
        mean = self.actor(inputs)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean), False)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """Mean wheel actions (unclipped) for raw actor inputs."""
        return self.actor(self.actor_normalizer(inputs))


def load_team_network(read: Callable[[str], bytes], where: Path) -> TeamActorCritic:
    """The network of a checkpoint (`network.json` + `model.safetensors`), its files' bytes
    from `read` (a manifest's checked reader); `where` names the folder in errors."""
    return read_network(read, where, TeamConfig, TeamActorCritic)


class TeamActor:
    """A decentralised team as a `Policy` of the centralised env (wheel actions): every live
    robot's mean action from its own local observation, clipped to [-1, 1]; a failed robot's 0.

    Args:
        network: The trained network (only its actor is used).
        scenario: The scenario of the env it drives (wheel limit, time limit).
    """

    def __init__(self, network: TeamActorCritic, scenario: Scenario) -> None:
        self.network, self.scenario = network, scenario
        self.local_layout = network.config.local_layout
        self.layout = ObservationLayout(scenario.n_robots, scenario.n_obstacle_obs)
        self.last_info: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        pass

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Wheel actions (B, 2 I) for global observations (B, D)."""
        obs = np.asarray(obs, dtype=np.float32)
        sc = self.scenario
        local = self.local_layout.from_global(obs, sc.robot.max_wheel_speed, sc.time_limit)
        inputs = torch.from_numpy(actor_inputs(local, self.network.config))
        wheels = self.network(inputs).clamp(-1.0, 1.0).numpy()
        wheels[~self.layout.flag(obs, "robot_alive")] = 0.0
        return wheels.reshape(len(obs), -1)

    def agent_actions(self, local: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """`{agent: (2,) action}` for the multi-agent env's `{agent: local observation}`: each
        robot's own forward pass on what it sees."""
        config = self.network.config
        with torch.no_grad():
            return {
                agent: self.network(torch.from_numpy(actor_inputs(o[None], config)))[0]
                .clamp(-1.0, 1.0)
                .numpy()
                for agent, o in local.items()
            }

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.act(np.asarray(obs)[None])[0]


def load_team_policy(
    checkpoint: Checkpoint, algo: str, run: str | Path, scenario: Scenario
) -> TeamActor:
    """The team of a run's checkpoint, checked against the scenario's team and slots."""
    network = load_team_network(checkpoint.read, checkpoint.folder)
    config = network.config
    if (config.n_robots, config.n_obstacles) != (scenario.n_robots, scenario.n_obstacle_obs):
        raise ValueError(
            f"{algo}:{run} was trained for n_robots={config.n_robots}, n_obstacle_obs="
            f"{config.n_obstacles}; this scenario has {scenario.n_robots}, "
            f"{scenario.n_obstacle_obs}"
        )
    return TeamActor(network, scenario)
