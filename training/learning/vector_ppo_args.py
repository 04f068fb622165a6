"""Hyperparameters of `ppo-vec` (`training.learning.vector_ppo`), torch-free so that the
hyperparameter table of `mrcap train` reads them without loading torch.

`Args` is the one place of their defaults: `hyperparams("ppo-vec", ...)` starts from
`default_hyperparams()` (these fields, plus the run folder's `env_kwargs`, `eval` and
`checkpoint_freq`), `--hp NAME=VALUE` overrides a field, and the learner rebuilds `Args` from
the run's `config.json`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

AUTORESET = ("same_step", "next_step")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Args:
    """PPO's hyperparameters (CleanRL's names where it has one).

    The defaults take the sizes of `mrcap train --algo ppo`'s (64 teams x 64 steps per rollout,
    10 epochs of minibatches of 512), with which both learners reach the goal of `open`.

    Attributes:
        n_envs: Teams B of the batched world (one `BatchWorld`).
        n_steps: Env steps T per team and rollout; a rollout holds B x T transitions.
        n_epochs: Passes over each rollout.
        minibatch_size: Transitions per gradient step.
        learning_rate: Adam's step size at the start.
        anneal_lr: Decay the step size linearly to 0 over `--timesteps`.
        adam_eps: Adam's epsilon.
        gamma: Discount per env step.
        gae_lambda: GAE's lambda.
        clip_coef: PPO's ratio clip epsilon.
        clip_vloss: Clip the value update around the rollout's values by `clip_coef` too.
        vf_coef: Weight of the value loss.
        ent_coef: Weight of the entropy bonus.
        max_grad_norm: Gradients are clipped to this global L2 norm.
        norm_adv: Normalise advantages per minibatch.
        norm_reward: Divide rewards by the running std of the discounted return (as
            `VecNormalize(norm_reward=True)`), clipped to +-`reward_clip`.
        reward_clip: See `norm_reward`.
        target_kl: Stop a rollout's epochs once the approximate KL exceeds this (None: never).
        hidden: Hidden layer widths of the actor and of the critic.
        activation: "tanh" or "relu".
        log_std_init: Initial log standard deviation of the actions.
        autoreset: The vector env's autoreset mode: "same_step" (truncated episodes bootstrap
            from the value of `info["final_obs"]`) or "next_step" (the step after an episode
            ends is a reset step, masked out of the update).
    """

    n_envs: int = 64
    n_steps: int = 64
    n_epochs: int = 10
    minibatch_size: int = 512
    learning_rate: float = 3e-4
    anneal_lr: bool = True
    adam_eps: float = 1e-5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_coef: float = 0.2
    clip_vloss: bool = False
    vf_coef: float = 0.5
    ent_coef: float = 0.0
    max_grad_norm: float = 0.5
    norm_adv: bool = True
    norm_reward: bool = True
    reward_clip: float = 10.0
    target_kl: float | None = None
    hidden: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    log_std_init: float = 0.0
    autoreset: str = "same_step"

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(self.hidden))
        for name in ("n_envs", "n_steps", "n_epochs", "minibatch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}={value!r}: must be an integer >= 1")
        if self.n_envs > MAX_TEAMS:
            raise ValueError(f"n_envs={self.n_envs}: at most {MAX_TEAMS} teams per run")
        positive = ("learning_rate", "adam_eps", "clip_coef", "max_grad_norm", "reward_clip")
        for name in positive:
            if not _number(getattr(self, name)) or not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be a finite number > 0")
        for name in ("gamma", "gae_lambda"):
            if not _number(getattr(self, name)) or not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be in [0, 1]")
        for name in ("vf_coef", "ent_coef"):
            if not _number(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be a finite number >= 0")
        if self.target_kl is not None and not (_number(self.target_kl) and self.target_kl > 0):
            raise ValueError(f"target_kl={self.target_kl!r}: must be None or a number > 0")
        if not _number(self.log_std_init):
            raise ValueError(f"log_std_init={self.log_std_init!r}: must be a finite number")
        if not self.hidden or not all(isinstance(h, int) and h >= 1 for h in self.hidden):
            raise ValueError(f"hidden={list(self.hidden)!r}: one or more integer widths >= 1")
        if self.activation not in ("tanh", "relu"):
            raise ValueError(f"activation={self.activation!r}: must be 'tanh' or 'relu'")
        if self.autoreset not in AUTORESET:
            raise ValueError(f"autoreset={self.autoreset!r}: must be one of {list(AUTORESET)}")

    @property
    def rollout_size(self) -> int:
        """Transitions per rollout, B x T."""
        return self.n_envs * self.n_steps

    @classmethod
    def from_hyperparams(cls, hp: dict[str, Any]) -> Args:
        """The `Args` of a run's merged hyperparameters (the fields of this class)."""
        return cls(**{f.name: hp[f.name] for f in dataclasses.fields(cls) if f.name in hp})


MAX_TEAMS = 4096
"""Most teams of one run: their first reset seeds fit in the run's seed block."""

THROUGHPUT = ["n_envs=256", "n_steps=32", "n_epochs=5"]
"""`--hp` items of the throughput settings: 4x the teams, half the gradient steps per sample
(docs/learned.md gives what they cost in learning on `open`)."""


def _number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


def default_hyperparams() -> dict[str, Any]:
    """`Args`' defaults as JSON values (tuples as lists)."""
    return {
        key: list(value) if isinstance(value, tuple) else value
        for key, value in dataclasses.asdict(Args()).items()
    }
