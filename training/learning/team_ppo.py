"""Decentralised teams: MAPPO and IPPO in plain torch on the batched world,
`mrcap train --algo mappo|ippo`.

Every robot is an agent driven by one shared actor from its own local observation (the
multi-agent env's, `AgentObservationLayout`, rebuilt from each team's global observation by
`AgentObservationLayout.from_global`) and sends its own wheel speeds; nothing passes between
robots at execution. Training is centralised where MAPPO says so:

* `mappo`: one value per team, of the team's global observation (the critic sees the whole
  world; `policies.learned.team`), so every robot of a team gets the team's advantage;
* `ippo`: one value per robot, of its own local observation, and an advantage per robot.

The team reward is shared. A robot that has failed (detached or unpowered, its `alive` flag
0) is left out of the policy loss and, with `ippo`, of the value loss; its wheels are held at
zero. Everything else is `training.learning.vector_ppo`'s: the `Args` hyperparameters (plus
`goal_scales` and `critic_frame` of `TeamConfig`), the rollout of B teams x T steps, GAE, the
clipped objective, reward scaling, the run folder, checkpoints and `--resume`. A minibatch is
`minibatch_size` team-steps with all their robots.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np
import torch

from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.observation.layout import ObservationLayout
from policies.learned.gaussian import gaussian_terms
from policies.learned.team import (
    TeamActor,
    TeamActorCritic,
    TeamConfig,
    actor_inputs,
    load_team_network,
)
from training.learning.ppo_rollout import gae
from training.learning.runs import RunFolder
from training.learning.vector_ppo import (
    VectorPPO,
    make_env,
    ppo_loss,
    run_learner,
)
from training.learning.vector_ppo_args import Args

CRITIC_OF = {"mappo": "central", "ippo": "local"}
"""The critic of each algorithm (`TeamConfig.critic`)."""


@dataclasses.dataclass
class TeamRollout:
    """(T, B, ...) tensors of one rollout of B teams of I robots.

    Attributes:
        actor_inputs: (T, B, I, Da) normalised actor inputs.
        critic_inputs: (T, B, Dc) normalised global inputs of the central critic (MAPPO).
        actions: (T, B, I, 2) sampled wheel actions.
        logprobs: (T, B, I) their log-probabilities.
        alive: (T, B, I) robots that acted (attached and powered).
        values: (T, B) team values (MAPPO) or (T, B, I) robot values (IPPO).
        rewards, terminated, dones, valid, has_final: (T, B) as `ppo_rollout.Rollout`.
        final_values: The value of a truncated episode's final observation, shaped as `values`.
    """

    actor_inputs: torch.Tensor
    critic_inputs: torch.Tensor
    actions: torch.Tensor
    logprobs: torch.Tensor
    alive: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    dones: torch.Tensor
    valid: torch.Tensor
    final_values: torch.Tensor
    has_final: torch.Tensor

    @classmethod
    def empty(cls, steps: int, teams: int, config: TeamConfig) -> TeamRollout:
        n = config.n_robots
        per_robot = config.critic == "local"

        def zeros(*shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
            return torch.zeros((steps, teams, *shape), dtype=dtype)

        value_shape = (n,) if per_robot else ()
        return cls(
            actor_inputs=zeros(n, config.actor_size),
            critic_inputs=zeros(0 if per_robot else config.critic_size),
            actions=zeros(n, 2),
            logprobs=zeros(n),
            alive=zeros(n, dtype=torch.bool),
            values=zeros(*value_shape),
            rewards=zeros(),
            terminated=zeros(),
            dones=zeros(),
            valid=zeros(dtype=torch.bool),
            final_values=zeros(*value_shape),
            has_final=zeros(dtype=torch.bool),
        )

    def advantages(
        self, last_value: torch.Tensor, gamma: float, lam: float
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE (advantages, returns), shaped as `values` (team rows broadcast over robots)."""
        extra = self.values.dim() - 2

        def spread(x: torch.Tensor) -> torch.Tensor:
            return x.reshape(*x.shape, *(1,) * extra)

        following = torch.cat([self.values[1:], last_value[None]])
        next_values = torch.where(spread(self.has_final), self.final_values, following)
        return gae(
            spread(self.rewards).expand_as(self.values), self.values, next_values,
            spread(self.terminated).expand_as(self.values),
            spread(self.dones).expand_as(self.values), gamma, lam,
        )  # fmt: skip


class TeamPPO(VectorPPO):
    """MAPPO or IPPO's state between iterations (see the module docstring).

    Args:
        env: The vector env in wheels action mode.
        args: PPO's hyperparameters.
        total_timesteps: The env-step budget the learning rate anneals over.
        seed: Seeds the network's initialisation, the generator and the first reset.
        config: The network's shape and critic (`TeamConfig`).
    """

    network: TeamActorCritic
    load_network = staticmethod(load_team_network)

    def __init__(
        self,
        env: TransportVectorEnv,
        args: Args,
        total_timesteps: int,
        seed: int,
        config: TeamConfig,
    ) -> None:
        if env.action_mode != "wheels":
            raise ValueError(f"a decentralised team sends wheel actions, not {env.action_mode!r}")
        self.env, self.args, self.total_timesteps = env, args, total_timesteps
        torch.manual_seed(seed)
        self.network = TeamActorCritic(config)
        self.central = config.critic == "central"
        self.layout = ObservationLayout(config.n_robots, config.n_obstacles)
        self.global_view = config.global_view
        self.wheel_limit = np.array([s.robot.max_wheel_speed for s in env.scenarios])
        self.time_limit = np.array([s.time_limit for s in env.scenarios])
        self.rollout = TeamRollout.empty(args.n_steps, args.n_envs, config)
        self.start(seed)

    def reset_env(self, seed: int) -> None:
        obs, _ = self.env.reset(seed=seed)
        self.raw_obs = obs
        self.needs_reset = torch.zeros(self.args.n_envs, dtype=torch.bool)
        self.rewards.returns.zero_()
        self.returns[:] = 0.0

    def _inputs(
        self, obs: np.ndarray, teams: np.ndarray | None = None
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """(actor inputs (B, I, Da), critic inputs (B, Dc) or None, alive (B, I)), raw, for the
        observations of every team or of the `teams` (a (B,) mask) only."""
        rows = slice(None) if teams is None else teams
        layout = self.env.local_layout
        local = layout.from_global(obs, self.wheel_limit[rows], self.time_limit[rows])
        actor = torch.from_numpy(actor_inputs(local, self.network.config))
        critic = torch.from_numpy(self.global_view.observe(obs)) if self.central else None
        return actor, critic, torch.from_numpy(self.layout.flag(obs, "robot_alive"))

    @torch.no_grad()
    def _value(self, obs: np.ndarray, teams: np.ndarray | None = None) -> torch.Tensor:
        """(B,) team values or (B, I) robot values of raw global observations (see `_inputs`)."""
        actor, critic, _ = self._inputs(obs, teams)
        network = self.network
        if self.central:
            return network.value_normalized(network.critic_normalizer(critic))
        return network.value_normalized(network.actor_normalizer(actor))

    def collect(self) -> torch.Tensor:
        """Fill the rollout with T steps of every team; the value after its last step."""
        started = time.perf_counter()
        r, network = self.rollout, self.network
        r.has_final.zero_()
        for t in range(self.args.n_steps):
            actor, critic, alive = self._inputs(self.raw_obs)
            network.actor_normalizer.update(actor[alive])
            actor = network.actor_normalizer(actor)
            with torch.no_grad():
                if self.central:
                    network.critic_normalizer.update(critic)
                    critic = network.critic_normalizer(critic)
                    r.critic_inputs[t] = critic
                    value = network.value_normalized(critic)
                else:
                    value = network.value_normalized(actor)
                distribution = network.distribution_normalized(actor)
                noise = torch.randn(distribution.loc.shape, generator=self.generator)
                action = distribution.loc + distribution.scale * noise
                r.logprobs[t] = distribution.log_prob(action).sum(-1)
            action[~alive] = 0.0
            r.actor_inputs[t], r.actions[t], r.alive[t], r.values[t] = actor, action, alive, value
            r.valid[t] = ~self.needs_reset
            env_started = time.perf_counter()
            next_obs, reward, terminated, truncated, info = self.env.step(
                action.reshape(self.args.n_envs, -1).numpy()
            )
            self.timing.env_s += time.perf_counter() - env_started
            done = terminated | truncated
            self._count_episodes(reward, done, info)
            done_t = torch.from_numpy(done)
            reward_t = torch.from_numpy(reward)
            r.rewards[t] = (
                self.rewards(reward_t, done_t) if self.args.norm_reward else reward_t.float()
            )
            r.terminated[t] = torch.from_numpy(terminated).float()
            r.dones[t] = done_t.float()
            if not self.next_step and truncated.any():
                rows = truncated & ~terminated
                final = self._value(info["final_obs"][rows], rows)
                r.final_values[t][torch.from_numpy(rows)] = final
                r.has_final[t] = torch.from_numpy(rows)
            if self.next_step:
                self.needs_reset = done_t
            self.raw_obs = next_obs
        steps = self.args.rollout_size
        self.global_step += steps
        self.timing.env_steps += steps
        last_value = self._value(self.raw_obs)
        self.timing.rollout_s += time.perf_counter() - started
        return last_value

    def update(self, last_value: torch.Tensor) -> dict[str, float]:
        """GAE, then `n_epochs` of minibatch SGD over team-steps; mean diagnostics."""
        started = time.perf_counter()
        args, r, network = self.args, self.rollout, self.network
        self.anneal_learning_rate()
        with torch.no_grad():
            advantages, returns = r.advantages(last_value, args.gamma, args.gae_lambda)
        keep = r.valid.reshape(-1)

        def rows(x: torch.Tensor) -> torch.Tensor:
            return x.reshape(-1, *x.shape[2:])[keep]

        batch = {
            "actor": rows(r.actor_inputs), "actions": rows(r.actions),
            "logprobs": rows(r.logprobs), "alive": rows(r.alive), "values": rows(r.values),
            "advantages": rows(advantages), "returns": rows(returns),
        }  # fmt: skip
        if self.central:  # every robot of a team takes the team's advantage
            batch["critic"] = rows(r.critic_inputs)
            batch["advantages"] = batch["advantages"][:, None].expand_as(batch["logprobs"])

        def minibatch_loss(mb: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict]:
            acting = mb["alive"]
            value_rows = slice(None) if self.central else acting
            log_prob, entropy = gaussian_terms(
                network.actor(mb["actor"]), network.log_std, mb["actions"]
            )
            values = network.value_normalized(mb["critic"] if self.central else mb["actor"])
            return ppo_loss(
                log_prob[acting], mb["logprobs"][acting], entropy[acting], values[value_rows],
                mb["values"][value_rows], mb["advantages"][acting], mb["returns"][value_rows],
                args,
            )  # fmt: skip

        diagnostics = self.sgd(batch, minibatch_loss)
        self.iteration += 1
        self.timing.update_s += time.perf_counter() - started
        return diagnostics

    def policy(self) -> TeamActor:
        return TeamActor(self.network, self.env.scenario)


def team_config(config: dict[str, Any], env: TransportVectorEnv, args: Args) -> TeamConfig:
    """The network of a run (its `config.json`) on its training env."""
    hp = config["hyperparams"]
    return TeamConfig(
        n_robots=env.scenario.n_robots,
        n_obstacles=env.scenario.n_obstacle_obs,
        critic=CRITIC_OF[config["algo"]],
        hidden=args.hidden,
        activation=args.activation,
        log_std_init=args.log_std_init,
        goal_scales=tuple(hp.get("goal_scales", ())),
        critic_frame=hp.get("critic_frame", "world"),
    )


def train_team_ppo(
    run: RunFolder, config: dict[str, Any], *, resume: bool, progress: bool = True
) -> dict[str, Any]:
    """Train (or resume) `mappo` or `ippo` in a run folder; the result record."""
    args = Args.from_hyperparams(config["hyperparams"])
    env = make_env(config, args)
    learner = TeamPPO(
        env, args, int(config["timesteps"]), int(config["seed"]), team_config(config, env, args)
    )
    return run_learner(run, config, learner, resume=resume, progress=progress)
