"""A PPO rollout of B teams x T steps in preallocated torch tensors, GAE over it, and the
running reward scale.

Bootstrapping: `next_values[t, b]` is the value of the observation that followed step t in
team b's own episode, before any reset. With same-step autoreset the env returns the next
episode's first observation at an episode's last step, so for a truncated episode the learner
writes the value of `info["final_obs"]` there (`Rollout.bootstrap`); with next-step autoreset
the observation after the last step is the final one, and the step after it is a reset step
that `valid` masks out of the update. A terminated step never bootstraps.
"""

from __future__ import annotations

import dataclasses

import torch

from policies.learned.gaussian import RunningNormalizer


@dataclasses.dataclass
class Rollout:
    """(T, B, ...) tensors of one rollout; `obs` is stored normalised (what the network read).

    Attributes:
        obs: (T, B, D) normalised observations.
        actions: (T, B, A) sampled actions (before clipping to the action space).
        logprobs: (T, B) log-probabilities of `actions` under the rollout's policy.
        values: (T, B) value estimates of `obs`.
        rewards: (T, B) rewards (scaled if the learner scales them).
        terminated: (T, B) 1.0 where the episode terminated at this step.
        dones: (T, B) 1.0 where the episode ended (terminated or truncated) at this step.
        valid: (T, B) False at next-step autoreset's reset steps (no transition of the policy).
        final_values: (T, B) the value of the final observation of a truncated episode, where
            `has_final` (same-step autoreset).
        has_final: (T, B) see `final_values`.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    logprobs: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    dones: torch.Tensor
    valid: torch.Tensor
    final_values: torch.Tensor
    has_final: torch.Tensor

    @classmethod
    def empty(cls, steps: int, teams: int, obs_size: int, action_size: int) -> Rollout:
        """Zeroed tensors for `steps` x `teams` transitions."""

        def zeros(*shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
            return torch.zeros((steps, teams, *shape), dtype=dtype)

        return cls(
            obs=zeros(obs_size),
            actions=zeros(action_size),
            logprobs=zeros(),
            values=zeros(),
            rewards=zeros(),
            terminated=zeros(),
            dones=zeros(),
            valid=zeros(dtype=torch.bool),
            final_values=zeros(),
            has_final=zeros(dtype=torch.bool),
        )

    @property
    def steps(self) -> int:
        return self.values.shape[0]

    def next_values(self, last_value: torch.Tensor) -> torch.Tensor:
        """(T, B) value of the observation after each step (see the module docstring).

        Args:
            last_value: (B,) value of the observation after the rollout's last step.
        """
        following = torch.cat([self.values[1:], last_value[None]])
        return torch.where(self.has_final, self.final_values, following)

    def flat(self, advantages: torch.Tensor, returns: torch.Tensor) -> dict[str, torch.Tensor]:
        """The valid transitions as flat (N, ...) tensors, with their advantages and returns."""
        keep = self.valid.reshape(-1)
        rows = {
            "obs": self.obs.reshape(-1, self.obs.shape[-1]),
            "actions": self.actions.reshape(-1, self.actions.shape[-1]),
            "logprobs": self.logprobs.reshape(-1),
            "values": self.values.reshape(-1),
            "advantages": advantages.reshape(-1),
            "returns": returns.reshape(-1),
        }
        return {key: value[keep] for key, value in rows.items()}


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    dones: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimates over (T, B) tensors, vectorised over the B teams.

    delta_t = r_t + gamma (1 - terminated_t) V'_t - V_t, with V'_t = `next_values[t]`;
    A_t = delta_t + gamma lam (1 - done_t) A_{t+1}: a truncated step bootstraps from V'_t but
    does not carry the next episode's advantage back.

    Returns:
        (advantages, returns = advantages + values), both (T, B).
    """
    deltas = rewards + gamma * (1.0 - terminated) * next_values - values
    carry = gamma * lam * (1.0 - dones)
    advantages = torch.empty_like(values)
    running = torch.zeros_like(values[0])
    for t in range(values.shape[0] - 1, -1, -1):
        running = deltas[t] + carry[t] * running
        advantages[t] = running
    return advantages, advantages + values


class RewardScaler:
    """Rewards divided by the running std of each team's discounted return, then clipped
    (`VecNormalize(norm_reward=True)`'s rule).

    Args:
        teams: Number of teams B.
        gamma: The discount of the return whose std scales the rewards.
        clip: Scaled rewards are clipped to +-this.
    """

    def __init__(self, teams: int, gamma: float, clip: float) -> None:
        self.gamma, self.clip = gamma, clip
        self.returns = torch.zeros(teams, dtype=torch.float64)
        self.stats = RunningNormalizer(1)

    def __call__(self, rewards: torch.Tensor, dones: torch.Tensor) -> torch.Tensor:
        """Scaled (B,) float32 rewards of one step; `dones` (B,) bool ends teams' returns."""
        self.returns = self.returns * self.gamma + rewards
        self.stats.update(self.returns[:, None])
        scaled = (rewards / self.stats.std()).clamp(-self.clip, self.clip)
        self.returns.masked_fill_(dones, 0.0)
        return scaled.to(torch.float32)

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {f"reward_{k}": v.clone() for k, v in self.stats.state_dict().items()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.stats.load_state_dict({k.removeprefix("reward_"): v for k, v in state.items()})
