"""PPO in plain torch on the batched world's vector env: `mrcap train --algo ppo-vec`.

CleanRL's `ppo_continuous_action.py` layout on `TransportVectorEnv` (B teams in one Pymunk
space): hyperparameters in one frozen `Args` (`training.learning.vector_ppo_args`), then

1. the env, the input view and the network (`policies.learned.gaussian`: observation
   normalisation as running mean/var buffers inside the network, a Gaussian policy with a
   state-independent log-std; with `--hp frame=path` the network reads the observation in the
   frame of the start-to-goal line and its twist is turned back into world axes,
   `policies.learned.view.LearnerView`, recorded in each checkpoint's `network.json`);
2. `VectorPPO.collect`: T steps of all B teams into a preallocated (T, B, ...) `Rollout`, one
   batched forward pass per step and no Python per team;
3. `VectorPPO.update`: GAE over the rollout (vectorised over B, `ppo_rollout.gae`), then
   `n_epochs` passes of minibatch SGD on the clipped objective (value clipping optional),
   gradients clipped, the learning rate annealed linearly over the budget;
4. `train_vector_ppo`: the run folder (`training.learning.runs`), progress bar, periodic
   evaluation (`training.learning.evaluation`), checkpoints (`vector_ppo_runs`), `--resume`.

A non-finite loss or gradient stops the run before the optimiser steps, with a one-line
message naming the last good checkpoint, which stays the one `latest.json` points at.
Autoreset: see `training.learning.ppo_rollout`. A run is deterministic given its seed on one
machine (one torch generator draws every action and minibatch; the env's episodes come from
its seeds); `--resume` continues from the newest checkpoint with fresh episodes (the physics
world's state is not checkpointed).
"""

from __future__ import annotations

import collections
import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from mrcap_env.envs.vector import TransportVectorEnv
from mrcap_env.errors import UsageError
from mrcap_env.protocol import RL_SEED, run_seeds
from policies.learned.gaussian import (
    VIEW_DEFAULTS,
    GaussianActor,
    GaussianActorCritic,
    NetworkConfig,
    env_action,
    gaussian_log_prob,
    gaussian_terms,
    load_network,
)
from policies.learned.view import LearnerView
from training.learning.evaluation import evaluate_on_seeds
from training.learning.ppo_rollout import RewardScaler, Rollout, gae
from training.learning.runs import RunFolder, run_scenario
from training.learning.vector_ppo_args import Args
from training.learning.vector_ppo_runs import GENERATOR_KEY, load_checkpoint, save_checkpoint


class NonFiniteLoss(RuntimeError):
    """The loss or the gradient norm of a minibatch is NaN or infinite."""


# 1. The env and the network --------------------------------------------------------------------


def make_env(config: dict[str, Any], args: Args) -> TransportVectorEnv:
    """The run's training scenario as `args.n_envs` teams of one batched world."""
    return TransportVectorEnv(
        args.n_envs,
        run_scenario(config, training=True),
        action_mode=config["action_mode"],
        autoreset_mode=args.autoreset,
    )


def view_record(config: dict[str, Any]) -> dict[str, Any]:
    """The run's input view (`NetworkConfig.view`) from its config (`frame`, ...)."""
    return {key: config.get(key, default) for key, default in VIEW_DEFAULTS.items()}


def build_network(
    env: TransportVectorEnv, args: Args, view: dict[str, Any] | None = None
) -> GaussianActorCritic:
    config = NetworkConfig(
        obs_size=env.single_observation_space.shape[0],
        action_size=env.single_action_space.shape[0],
        hidden=args.hidden,
        activation=args.activation,
        log_std_init=args.log_std_init,
        view=dict(view or VIEW_DEFAULTS),
    )
    size = config.learner_view(env.layout, env.action_mode).size
    return GaussianActorCritic(dataclasses.replace(config, obs_size=size))


def ppo_loss(
    new_logprob: torch.Tensor,
    old_logprob: torch.Tensor,
    entropy: torch.Tensor,
    new_value: torch.Tensor,
    old_value: torch.Tensor,
    advantages: torch.Tensor,
    returns: torch.Tensor,
    args: Args,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The clipped surrogate, value and entropy terms of one minibatch, and diagnostics."""
    log_ratio = new_logprob - old_logprob
    ratio = log_ratio.exp()
    if args.norm_adv:
        advantages = (advantages - advantages.mean()) / (advantages.std(unbiased=False) + 1e-8)
    clipped = ratio.clamp(1.0 - args.clip_coef, 1.0 + args.clip_coef)
    policy_loss = torch.max(-advantages * ratio, -advantages * clipped).mean()
    value_error = (new_value - returns).square()
    if args.clip_vloss:
        near = old_value + (new_value - old_value).clamp(-args.clip_coef, args.clip_coef)
        value_error = torch.max(value_error, (near - returns).square())
    value_loss = 0.5 * value_error.mean()
    entropy_mean = entropy.mean()
    loss = policy_loss - args.ent_coef * entropy_mean + args.vf_coef * value_loss
    with torch.no_grad():
        stats = {
            "policy_loss": policy_loss.detach(),
            "value_loss": value_loss.detach(),
            "entropy": entropy_mean.detach(),
            "approx_kl": ((ratio - 1.0) - log_ratio).mean(),
            "clip_fraction": ((ratio - 1.0).abs() > args.clip_coef).float().mean(),
        }
    return loss, stats


# 2.-3. The learner ------------------------------------------------------------------------------


@dataclasses.dataclass
class Timing:
    """Wall time [s] of rollouts (env steps included), env steps alone, and updates."""

    rollout_s: float = 0.0
    env_s: float = 0.0
    update_s: float = 0.0
    env_steps: int = 0


class VectorPPO:
    """PPO's state between iterations: env, network, optimiser, rollout, generator.

    Args:
        env: The vector env (its autoreset mode must be `args.autoreset`).
        args: Hyperparameters.
        total_timesteps: The env-step budget the learning rate anneals over.
        seed: Seeds the network's initialisation, the generator and the first reset.
        view: What the network reads (`NetworkConfig.view`; None: the raw observation).
    """

    load_network = staticmethod(load_network)
    """What rebuilds the network of a checkpoint (`restore`)."""

    def __init__(
        self,
        env: TransportVectorEnv,
        args: Args,
        total_timesteps: int,
        seed: int,
        view: dict[str, Any] | None = None,
    ) -> None:
        self.env, self.args, self.total_timesteps = env, args, total_timesteps
        torch.manual_seed(seed)
        self.network = build_network(env, args, view)
        self.view: LearnerView = self.network.config.learner_view(env.layout, env.action_mode)
        obs_size, action_size = self.network.config.obs_size, self.network.config.action_size
        self.rollout = Rollout.empty(args.n_steps, args.n_envs, obs_size, action_size)
        self.start(seed)

    def start(self, seed: int) -> None:
        """What every learner of this family starts from once its network and rollout exist:
        the optimiser, the generator, the reward scale, the counters and the first reset."""
        args = self.args
        self.parameters = list(self.network.parameters())
        self.optimizer = torch.optim.Adam(
            self.parameters, lr=args.learning_rate, eps=args.adam_eps, fused=True
        )
        self.generator = torch.Generator().manual_seed(seed)
        self.rewards = RewardScaler(args.n_envs, args.gamma, args.reward_clip)
        self.next_step = args.autoreset == "next_step"
        self.global_step = 0
        self.iteration = 0
        self.timing = Timing()
        self.returns = np.zeros(args.n_envs)
        self.successes: collections.deque[bool] = collections.deque(maxlen=100)
        self.reset_env(run_seeds(RL_SEED, seed).start)

    def reset_env(self, seed: int) -> None:
        """Start every team's episode (team b from seed `seed + b`, in the RL training range of
        `mrcap_env.protocol`, which no test layout uses)."""
        obs, _ = self.env.reset(seed=seed)
        self.raw_obs = obs
        self.obs = torch.from_numpy(self.view.observe(obs))
        self.needs_reset = torch.zeros(self.args.n_envs, dtype=torch.bool)
        self.rewards.returns.zero_()
        self.returns[:] = 0.0

    def _act(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(action, log-probability, value) for normalised observations (B, D), under no_grad."""
        mean, log_std = self.network.actor(obs), self.network.log_std
        noise = torch.randn(mean.shape, generator=self.generator)
        action = mean + log_std.exp() * noise
        return action, gaussian_log_prob(mean, log_std, action), self.network.value_normalized(obs)

    @torch.no_grad()
    def _value(self, raw_obs: np.ndarray) -> torch.Tensor:
        inputs = torch.from_numpy(self.view.observe(raw_obs))
        return self.network.value_normalized(self.network.normalizer(inputs))

    @torch.no_grad()
    def collect(self) -> torch.Tensor:
        """Fill the rollout with T steps of every team; the (B,) value after its last step."""
        started = time.perf_counter()
        r, normalizer = self.rollout, self.network.normalizer
        r.has_final.zero_()
        for t in range(self.args.n_steps):
            normalizer.update(self.obs)
            obs = normalizer(self.obs)
            action, logprob, value = self._act(obs)
            r.obs[t], r.actions[t], r.logprobs[t], r.values[t] = obs, action, logprob, value
            torch.logical_not(self.needs_reset, out=r.valid[t])
            actions = action.numpy()
            if not self.view.identity:
                actions = env_action(self.view, actions, self.raw_obs)
            env_started = time.perf_counter()
            next_obs, reward, terminated, truncated, info = self.env.step(actions)
            self.timing.env_s += time.perf_counter() - env_started
            done = terminated | truncated
            self._count_episodes(reward, done, info)
            done_t, reward_t = torch.from_numpy(done), torch.from_numpy(reward)
            r.rewards[t] = self.rewards(reward_t, done_t) if self.args.norm_reward else reward_t
            r.terminated[t] = torch.from_numpy(terminated)
            r.dones[t] = done_t
            if not self.next_step and truncated.any():
                rows = truncated & ~terminated
                r.final_values[t][torch.from_numpy(rows)] = self._value(info["final_obs"][rows])
                r.has_final[t] = torch.from_numpy(rows)
            if self.next_step:
                self.needs_reset = done_t
            self.raw_obs = next_obs
            self.obs = torch.from_numpy(self.view.observe(next_obs))
        steps = self.args.rollout_size
        self.global_step += steps
        self.timing.env_steps += steps
        last_value = self._value(self.raw_obs)
        self.timing.rollout_s += time.perf_counter() - started
        return last_value

    def _count_episodes(self, reward: np.ndarray, done: np.ndarray, info: dict) -> None:
        self.returns += reward
        if done.any():
            source = info["final_info"] if "final_info" in info else info
            self.successes.extend(bool(s) for s in source["is_success"][done])
            self.returns[done] = 0.0

    def update(self, last_value: torch.Tensor) -> dict[str, float]:
        """GAE, then `n_epochs` of minibatch SGD on the rollout; mean diagnostics."""
        started = time.perf_counter()
        args, r, network = self.args, self.rollout, self.network
        self.anneal_learning_rate()
        with torch.no_grad():
            advantages, returns = gae(
                r.rewards, r.values, r.next_values(last_value), r.terminated, r.dones,
                args.gamma, args.gae_lambda,
            )  # fmt: skip

        def minibatch_loss(mb: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict]:
            log_prob, entropy = gaussian_terms(
                network.actor(mb["obs"]), network.log_std, mb["actions"]
            )
            return ppo_loss(
                log_prob, mb["logprobs"], entropy, network.value_normalized(mb["obs"]),
                mb["values"], mb["advantages"], mb["returns"], args,
            )  # fmt: skip

        diagnostics = self.sgd(r.flat(advantages, returns), minibatch_loss)
        self.iteration += 1
        self.timing.update_s += time.perf_counter() - started
        return diagnostics

    def anneal_learning_rate(self) -> None:
        """Set the step size for this update: linear from `learning_rate` to 0 over the budget."""
        args = self.args
        if args.anneal_lr:
            fraction = max(0.0, 1.0 - (self.global_step - args.rollout_size) / self.total_timesteps)
            for group in self.optimizer.param_groups:
                group["lr"] = fraction * args.learning_rate

    def sgd(
        self,
        batch: dict[str, torch.Tensor],
        minibatch_loss: Callable[[dict[str, torch.Tensor]], tuple[torch.Tensor, dict]],
    ) -> dict[str, float]:
        """`n_epochs` passes over the rows of `batch` (tensors of N rows each), shuffled once an
        epoch (one gather) and cut into minibatches; mean diagnostics of `minibatch_loss`.

        Raises:
            NonFiniteLoss: A loss, gradient norm or weight that is NaN or infinite, before the
                optimiser takes that step.
        """
        args = self.args
        n = len(next(iter(batch.values())))
        sums: dict[str, float] = collections.defaultdict(float)
        minibatches = 0
        for _ in range(args.n_epochs):
            order = torch.randperm(n, generator=self.generator)
            shuffled = {key: value.index_select(0, order) for key, value in batch.items()}
            for start in range(0, n, args.minibatch_size):
                mb = {
                    key: value[start : start + args.minibatch_size]
                    for key, value in shuffled.items()
                }
                loss, stats = minibatch_loss(mb)
                if not torch.isfinite(loss):
                    raise NonFiniteLoss(f"the loss became {loss.item()}")
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                norm = torch.nn.utils.clip_grad_norm_(self.parameters, args.max_grad_norm)
                if not torch.isfinite(norm):
                    raise NonFiniteLoss(f"the gradient norm became {norm.item()}")
                self.optimizer.step()
                minibatches += 1
                for key, value in stats.items():
                    sums[key] += float(value)
            if args.target_kl is not None and float(stats["approx_kl"]) > args.target_kl:
                break
        if not all(torch.isfinite(p).all() for p in self.parameters):
            raise NonFiniteLoss("the weights became non-finite")
        return {key: value / max(minibatches, 1) for key, value in sums.items()}

    def iterate(self) -> dict[str, float]:
        """One rollout and its update."""
        return self.update(self.collect())

    # Checkpoints ------------------------------------------------------------------------------

    def trainer_tensors(self) -> dict[str, torch.Tensor]:
        return {**self.rewards.state_dict(), GENERATOR_KEY: self.generator.get_state()}

    def counters(self) -> dict[str, int]:
        return {"global_step": self.global_step, "iteration": self.iteration}

    def policy(self) -> GaussianActor:
        """The current network as the deterministic policy that evaluation runs."""
        return GaussianActor(self.network, self.view)

    def save(self, run: RunFolder) -> Any:
        """A checkpoint of the learner's state in `run`; its folder."""
        return save_checkpoint(
            run, self.network, self.optimizer, self.trainer_tensors(), self.counters()
        )

    def restore(self, folder: Any, seed: int) -> None:
        """Continue from a checkpoint folder; fresh episodes from a seed derived from `seed`
        and the checkpoint's iteration."""
        checkpoint = load_checkpoint(folder, self.load_network)
        self.network.load_state_dict(checkpoint.network.state_dict())
        self.optimizer.load_state_dict(checkpoint.optimizer_state)
        tensors = dict(checkpoint.tensors)
        self.generator.set_state(tensors.pop(GENERATOR_KEY))
        self.rewards.load_state_dict(tensors)
        self.global_step = int(checkpoint.counters["global_step"])
        self.iteration = int(checkpoint.counters["iteration"])
        fresh = np.random.SeedSequence([seed, self.iteration]).generate_state(1)[0]
        block = run_seeds(RL_SEED, seed)
        self.reset_env(block.start + int(fresh) % (len(block) - self.args.n_envs))


# 4. The run ----------------------------------------------------------------------------------


def _next_multiple(value: int, every: int) -> float:
    return (value // every + 1) * every if every else math.inf


def train_vector_ppo(
    run: RunFolder, config: dict[str, Any], *, resume: bool, progress: bool = True
) -> dict[str, Any]:
    """Train (or resume) `ppo-vec` in a run folder; the result record (also `result.json`)."""
    args = Args.from_hyperparams(config["hyperparams"])
    learner = VectorPPO(
        make_env(config, args), args, int(config["timesteps"]), int(config["seed"]),
        view_record(config),
    )  # fmt: skip
    return run_learner(run, config, learner, resume=resume, progress=progress)


def run_learner(
    run: RunFolder, config: dict[str, Any], learner: Any, *, resume: bool, progress: bool
) -> dict[str, Any]:
    """The run of an on-policy torch learner (`VectorPPO`, `training.learning.team_ppo`):
    iterations to the budget with a progress bar, periodic evaluation on the validation seeds,
    checkpoints, `--resume`; the result record.

    `learner` has `env`, `global_step`, `iteration`, `timing` (`Timing`), `iterate()`,
    `policy()` (what evaluation runs), `save(run)` and `restore(folder, seed)`.
    """
    hp = config["hyperparams"]
    total, seed = int(config["timesteps"]), int(config["seed"])
    latest = run.latest_checkpoint() if resume else None
    if latest is not None:
        learner.restore(latest[0], seed)
    evaluations = run.read_evaluations()
    eval_every, checkpoint_every = int(hp["eval"]["freq"]), int(hp["checkpoint_freq"])
    next_eval = _next_multiple(learner.global_step, eval_every)
    next_checkpoint = _next_multiple(learner.global_step, checkpoint_every)
    start_step, started, eval_s = learner.global_step, time.perf_counter(), 0.0

    def rates() -> dict[str, float]:
        t = learner.timing
        learn = t.rollout_s + t.update_s
        return {
            "steps": learner.global_step - start_step,
            "wall_time_s": time.perf_counter() - started,
            "train_steps_per_s": t.env_steps / max(learn, 1e-9),
            "env_only_steps_per_s": t.env_steps / max(t.env_s, 1e-9),
            "env_time_share": t.env_s / max(learn, 1e-9),
            "rollout_time_s": t.rollout_s,
            "update_time_s": t.update_s,
            "eval_time_s": eval_s,
        }

    def evaluate() -> dict[str, Any]:
        return evaluate_on_seeds(
            config, learner.policy(), hp["eval"]["seed"], hp["eval"]["episodes"]
        )

    bar = tqdm(
        total=total,
        initial=min(learner.global_step, total),
        unit="step",
        desc=f"{config['algo']} {config['scenario']}",
        disable=not progress,
        smoothing=0.05,
    )
    try:
        while learner.global_step < total:
            try:
                diagnostics = learner.iterate()
            except NonFiniteLoss as error:
                kept = run.latest_checkpoint()
                where = f"kept the last good checkpoint {kept[0]}" if kept else "no checkpoint yet"
                raise UsageError(
                    f"{config['algo']}: {error} at iteration {learner.iteration + 1} (env step "
                    f"{learner.global_step}); stopped, {where} (lower --hp learning_rate?)"
                ) from None
            bar.update(min(learner.global_step, total) - bar.n)
            if learner.global_step >= next_eval:
                eval_started = time.perf_counter()
                summary = evaluate()
                eval_s += time.perf_counter() - eval_started
                record = {"timesteps": learner.global_step, **summary, **rates(), **diagnostics}
                evaluations.append(record)
                run.write_evaluations(evaluations)
                next_eval = _next_multiple(learner.global_step, eval_every)
                bar.set_postfix(
                    success=f"{summary['success_rate']:.0%}",
                    dist=f"{summary['distance_to_goal_m']:.2f}",
                    sps=f"{record['train_steps_per_s']:.0f}",
                )
            if learner.global_step >= next_checkpoint:
                learner.save(run)
                next_checkpoint = _next_multiple(learner.global_step, checkpoint_every)
    finally:
        bar.close()
        learner.env.close()
    result_rates = rates()
    final = learner.save(run)
    summary = evaluate()
    return {
        "checkpoint": str(final.relative_to(run.path)),
        "timesteps": learner.global_step,
        "final_eval": summary,
        **result_rates,
        "torch_threads": torch.get_num_threads(),
    }
