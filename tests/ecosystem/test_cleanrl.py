"""A CleanRL-style PPO loop (`ppo_continuous_action.py`, shortened) that knows only an env id."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions.normal import Normal

from mrcap_env import ENV_IDS


def make_env(env_id: str, gamma: float):
    def thunk() -> gym.Env:
        env = gym.make(env_id)
        env = gym.wrappers.FlattenObservation(env)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env = gym.wrappers.ClipAction(env)
        env = gym.wrappers.NormalizeObservation(env)
        env = gym.wrappers.TransformObservation(env, lambda o: np.clip(o, -10, 10), None)
        env = gym.wrappers.NormalizeReward(env, gamma=gamma)
        return gym.wrappers.TransformReward(env, lambda r: float(np.clip(r, -10, 10)))

    return thunk


class Agent(nn.Module):
    def __init__(self, obs_size: int, act_size: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(nn.Linear(obs_size, 64), nn.Tanh(), nn.Linear(64, 1))
        self.actor_mean = nn.Sequential(nn.Linear(obs_size, 64), nn.Tanh(), nn.Linear(64, act_size))
        self.actor_logstd = nn.Parameter(torch.zeros(1, act_size))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def action_and_value(self, x: torch.Tensor, action: torch.Tensor | None = None):
        mean = self.actor_mean(x)
        dist = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        action = dist.sample() if action is None else action
        return action, dist.log_prob(action).sum(1), dist.entropy().sum(1), self.critic(x)


def ppo(env_id: str, total_timesteps: int, num_envs: int = 2, num_steps: int = 128,
        seed: int = 0, gamma: float = 0.99, gae_lambda: float = 0.95, epochs: int = 2,
        minibatches: int = 4, clip: float = 0.2, lr: float = 3e-4) -> list[float]:  # fmt: skip
    """Train; print and return every finished episode's return (CleanRL's log lines)."""
    torch.manual_seed(seed)
    envs = gym.vector.SyncVectorEnv([make_env(env_id, gamma) for _ in range(num_envs)])
    obs_size = int(np.prod(envs.single_observation_space.shape))
    act_size = int(np.prod(envs.single_action_space.shape))
    agent = Agent(obs_size, act_size)
    optimizer = torch.optim.Adam(agent.parameters(), lr=lr, eps=1e-5)
    shape = (num_steps, num_envs)
    obs_buf, act_buf = torch.zeros((*shape, obs_size)), torch.zeros((*shape, act_size))
    logp_buf, rew_buf, done_buf, val_buf = (torch.zeros(shape) for _ in range(4))
    returns_seen: list[float] = []
    next_obs = torch.tensor(envs.reset(seed=seed)[0], dtype=torch.float32)
    next_done = torch.zeros(num_envs)
    global_step = 0
    for _ in range(total_timesteps // (num_envs * num_steps)):
        for step in range(num_steps):
            global_step += num_envs
            obs_buf[step], done_buf[step] = next_obs, next_done
            with torch.no_grad():
                action, logp, _, value = agent.action_and_value(next_obs)
            val_buf[step], act_buf[step], logp_buf[step] = value.flatten(), action, logp
            next_obs, reward, term, trunc, infos = envs.step(action.numpy())
            rew_buf[step] = torch.tensor(reward, dtype=torch.float32)
            next_obs = torch.tensor(next_obs, dtype=torch.float32)
            next_done = torch.tensor(np.logical_or(term, trunc), dtype=torch.float32)
            if "episode" in infos:
                for i in np.flatnonzero(infos["_episode"]):
                    episodic_return = float(infos["episode"]["r"][i])
                    print(f"global_step={global_step}, episodic_return={episodic_return}")
                    returns_seen.append(episodic_return)
        with torch.no_grad():  # generalised advantage estimation
            next_value = agent.value(next_obs).flatten()
            advantages, last = torch.zeros(shape), torch.zeros(num_envs)
            for t in reversed(range(num_steps)):
                nonterminal = 1.0 - (next_done if t == num_steps - 1 else done_buf[t + 1])
                following = next_value if t == num_steps - 1 else val_buf[t + 1]
                delta = rew_buf[t] + gamma * following * nonterminal - val_buf[t]
                advantages[t] = last = delta + gamma * gae_lambda * nonterminal * last
            returns = advantages + val_buf
        b_obs, b_act = obs_buf.reshape(-1, obs_size), act_buf.reshape(-1, act_size)
        b_logp, b_adv, b_ret = logp_buf.flatten(), advantages.flatten(), returns.flatten()
        batch = num_envs * num_steps
        for _ in range(epochs):
            for mb in np.array_split(np.random.default_rng(seed).permutation(batch), minibatches):
                _, logp, entropy, value = agent.action_and_value(b_obs[mb], b_act[mb])
                ratio = (logp - b_logp[mb]).exp()
                adv = (b_adv[mb] - b_adv[mb].mean()) / (b_adv[mb].std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - clip, 1 + clip)).mean()
                v_loss = 0.5 * ((value.flatten() - b_ret[mb]) ** 2).mean()
                loss = pg_loss + 0.5 * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
                optimizer.step()
    envs.close()
    return returns_seen


def test_cleanrl_style_ppo_on_a_registered_id_reports_episodes(capsys) -> None:
    env_id = "mrcap_env:mrcap/Transport-open-twist-v0"  # the form that imports the package
    horizon = ENV_IDS["mrcap/Transport-open-twist-v0"]["max_episode_steps"]
    steps = 128 * (horizon // 128 + 1)  # per env: just over one episode
    returns = ppo(env_id, total_timesteps=2 * steps)
    lines = re.findall(r"global_step=(\d+), episodic_return=(\S+)", capsys.readouterr().out)
    assert len(lines) == len(returns) == 2
    assert all(int(step) == 2 * horizon for step, _ in lines)
    assert all(np.isfinite(r) for r in returns)
