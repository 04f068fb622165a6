"""Hyperparameters of every learner: one preset per algorithm and scenario (rl-zoo3's idea).

`hyperparams(algo, scenario, overrides)` starts from `DEFAULTS[algo]`, applies
`PRESETS[(algo, scenario)]` if there is one, then the caller's overrides (`mrcap train --hp
key=value`, dotted keys for nested entries). An unknown key raises, except inside the
free-form dicts handed on to Stable-Baselines3 or the env (`algo_kwargs`, `policy_kwargs`,
`env_kwargs`), which those check themselves. The merged values are recorded in the run
folder's `config.json`.

Keys (RL: `ppo`, `sac`, `ppo-shared`):

| key | meaning |
|---|---|
| `n_envs` | teams of the batched world per process (`ppo-shared`: slots = teams x robots) |
| `batched` | true: the batched world (one `BatchWorld` per process); false: SB3's `DummyVecEnv` of single envs (`ppo-shared`: PettingZoo copies) |
| `processes` | worker processes, each stepping its own batch of `n_envs` teams (SB3's `SubprocVecEnv`); 1: in the training process |
| `normalize` | `VecNormalize` arguments (`norm_obs`, `norm_reward`, `clip_obs`, `gamma`), or None |
| `policy_kwargs` | SB3 `policy_kwargs` (`net_arch`, `log_std_init`, ...) |
| `algo_kwargs` | SB3 algorithm arguments (`learning_rate`, `n_steps`, `batch_size`, ...) |
| `env_kwargs` | scenario overrides of the *training* env (evaluation uses the preset as is) |
| `eval` | periodic evaluation: every `freq` env steps, `episodes` episodes from seed `seed` on |
| `checkpoint_freq` | env steps between checkpoints |
| `init` | PPO only: `run` a BC or DAgger run folder whose actor (weights, input view, normalisation) PPO starts from, `log_std` its initial log standard deviation, `critic` the fresh critic's MLP, `actor_warmup_steps` env steps during which only the critic learns (`training.learning.finetune`) |

Keys (`ppo-vec`): the fields of `training.learning.vector_ppo_args.Args` (`n_envs`, `n_steps`,
`learning_rate`, ...), `env_kwargs`, `eval`, `checkpoint_freq` as above, and the input view
`frame`, `inputs`, `goal_scales`, `obstacle_features` as for imitation below (default: the raw
observation; recorded in each checkpoint's `network.json`).

Keys (`mappo`, `ippo`): those of `ppo-vec` but the input view, plus `goal_scales` (the actor also
reads tanh(payload_to_goal / s) of each robot's local observation) and `critic_frame` (`world` or
`path`: the axes of MAPPO's centralised critic) of `policies.learned.team.TeamConfig`;
`minibatch_size` counts team-steps, each with all its robots.

Keys (imitation: `bc`, `dagger`):

| key | meaning |
|---|---|
| `frame` | `"path"`: the learner sees observations (and twists) in the frame of the initial straight path (`policies.learned.view`); `"world"`: as the env gives them |
| `inputs` | `"all"` slices, `"payload"`: without the robots' offsets, headings and wheels (`policies.learned.view.PAYLOAD_INPUTS`; the expert's twist does not depend on them), or a list of observation slice names |
| `obstacle_features` | append per obstacle slot tanh(edge gap / 1 m) and the unit vector to it (`LearnerView`) |
| `goal_scales` | append tanh(payload_to_goal / s) for each s [m]: the final approach's resolution (`LearnerView`) |
| `net_arch`, `activation` | the actor MLP |
| `learning_rate`, `batch_size`, `weight_decay`, `final_lr_fraction` | `imitation.BCTrainer` |
| `gradient_steps` | BC: in total; DAgger: per round |
| `noise_std`, `noise_correlation` | BC demonstrations and DAgger's round 0: AR(1) noise added to the executed action (DART, Laskey et al. 2017), std drawn uniformly from the range per episode, correlation from the list; the recorded action is the expert's own |
| `labels` | DAgger's labeller: `"shadow"` (the closed-loop expert replayed on the learner's observations, `imitation.ShadowLabeler`) or `"stateless"` (`PlannerExpert.label`) |
| `takeover` | DAgger's learner rounds: the expert executes its own action at steps where the learner's differs by more than this (largest component, normalised units; None: never) (`imitation.TakeoverActor`) |
| `rounds`, `max_episode_steps` | DAgger: rounds after round 0; cap on a learner rollout |
| `expert_steps`, `expert_gradient_steps` | DAgger's round 0 (the expert acts): env steps (None: an even share of `--timesteps`) and gradient steps (None: `gradient_steps`) |
| `workers` | processes for rollouts and labels |
| `batch` | demonstrations and DAgger rollouts run this many episodes at a time as the teams of one batched world (1: the single env) |
| `eval`, `checkpoint_freq` | as above, in gradient steps (BC) or rounds (DAgger); `eval.freq` 0: only the final evaluation (the default: each DAgger round already reports its rollouts' success) |
"""  # noqa: E501

from __future__ import annotations

import argparse
import copy
from typing import Any

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.protocol import VALIDATION_SEED, tier_of
from mrcap_env.scenario.documents import json_or_text
from training.learning.vector_ppo_args import default_hyperparams

FREE_FORM = ("algo_kwargs", "policy_kwargs", "env_kwargs")
EVAL_SEED = VALIDATION_SEED
"""First seed of the periodic evaluation during training (`mrcap_env.protocol`: disjoint from
the test seeds, the demonstrations', DAgger's rollouts' and the RL training envs')."""


_EVAL = {"freq": 50_000, "episodes": 10, "seed": EVAL_SEED}
_IMITATION = {
    "frame": "path",
    "inputs": "all",
    "goal_scales": [0.05, 0.5],
    "obstacle_features": False,
    "net_arch": [256, 256],
    "activation": "relu",
    "learning_rate": 1e-3,
    "batch_size": 256,
    "weight_decay": 0.0,
    "final_lr_fraction": 0.05,
    "workers": 2,
    "batch": 16,
    "eval": {"freq": 0, "episodes": 10, "seed": EVAL_SEED},
}

_PPO: dict[str, Any] = {
    "n_envs": 64,
    "batched": True,
    "processes": 1,
    "normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "gamma": 0.99},
    "policy_kwargs": {"net_arch": [64, 64]},
    "algo_kwargs": {  # 64 teams x 64 steps = 4096 per rollout, 80 gradient steps of 512
        "n_steps": 64,
        "batch_size": 512,
        "n_epochs": 10,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "learning_rate": 3e-4,
        "ent_coef": 0.0,
    },
    "env_kwargs": {},
    "eval": dict(_EVAL),
    "checkpoint_freq": 50_000,
    "init": {"run": None, "log_std": -1.6, "critic": [256, 256], "actor_warmup_steps": 0},
}
"""PPO on the centralised env (and the base of parameter-shared PPO). Sized for the batched
world: on `open` these settings need about twice the samples of `SAMPLE_EFFICIENT_PPO` to
reach the goal but train about three times as fast, so they get there sooner (docs/learned.md)."""

SAMPLE_EFFICIENT_PPO = ["n_envs=8", "algo_kwargs.n_steps=256", "algo_kwargs.batch_size=256"]
"""`--hp` items of the earlier PPO defaults (2048 steps per rollout, 80 gradient steps of
256), with which the documented PPO runs on `open` and `random` were trained."""

DEFAULTS: dict[str, dict[str, Any]] = {
    "bc": {
        **_IMITATION,
        "gradient_steps": 20_000,
        "noise_std": [0.1, 0.5],
        "noise_correlation": [0.9, 0.98],
        "checkpoint_freq": 10_000,
    },
    "dagger": {
        **_IMITATION,
        "gradient_steps": 5_000,
        "noise_std": [0.0, 0.0],
        "noise_correlation": [0.0],
        "labels": "shadow",
        "takeover": None,
        "rounds": 6,
        "expert_steps": None,
        "expert_gradient_steps": None,
        "max_episode_steps": None,
        "checkpoint_freq": 1,
    },
    "ppo": _PPO,
    "sac": {
        "n_envs": 1,
        "batched": True,
        "processes": 1,
        "normalize": {"norm_obs": True, "norm_reward": False, "clip_obs": 10.0, "gamma": 0.99},
        "policy_kwargs": {"net_arch": [256, 256]},
        "algo_kwargs": {
            "learning_rate": 3e-4,
            "buffer_size": 300_000,
            "batch_size": 256,
            "learning_starts": 5_000,
            "gamma": 0.99,
            "tau": 0.005,
            "train_freq": 1,
            "gradient_steps": 1,
        },
        "env_kwargs": {},
        "eval": dict(_EVAL, freq=10_000),
        "checkpoint_freq": 10_000,
    },
    "ppo-shared": {  # slots = teams x robots, so fewer teams and steps per rollout
        **_PPO,
        "n_envs": 4,
        "algo_kwargs": {**_PPO["algo_kwargs"], "n_steps": 128, "batch_size": 256},
    },
    "ppo-vec": {
        **default_hyperparams(),
        "frame": "world",
        "inputs": "all",
        "goal_scales": [],
        "obstacle_features": False,
        "env_kwargs": {},
        "eval": dict(_EVAL),
        "checkpoint_freq": 50_000,
    },
    **{
        algo: {
            **default_hyperparams(),
            "goal_scales": [],
            "critic_frame": "world",
            "env_kwargs": {},
            "eval": dict(_EVAL),
            "checkpoint_freq": 50_000,
        }
        for algo in ("mappo", "ippo")
    },
}
"""Defaults per algorithm (any scenario)."""

_SHAPED = {
    "reward": {"progress": 0.0, "geodesic": 10.0},
    "goal_tolerance": 0.05,
    "settle_speed": 0.1,
}
"""Training env of the RL presets on `random`: progress along the geodesic to the goal as a
potential-based shaping term, a tighter goal tolerance and a settle speed to stop at it."""

PRESETS: dict[tuple[str, str], dict[str, Any]] = {
    ("bc", "random"): {"gradient_steps": 60_000},
    ("bc", "open"): {"gradient_steps": 30_000},
    ("dagger", "random"): {
        "net_arch": [512, 512, 512],
        "obstacle_features": True,
        "rounds": 3,
        "expert_steps": 500_000,
        "expert_gradient_steps": 60_000,
        "gradient_steps": 15_000,
        "takeover": 0.2,
        "noise_std": [0.1, 0.5],
        "noise_correlation": [0.9, 0.98],
    },
    ("ppo-vec", "random"): {  # PPO from scratch on random (docs/learned.md)
        "frame": "path",
        "goal_scales": [0.05, 0.5],
        "env_kwargs": _SHAPED,
        "eval": {"freq": 1_000_000, "episodes": 20},
    },
    **{
        (algo, "random"): {  # decentralised teams on random (docs/multi-agent.md)
            "critic_frame": "path",
            "goal_scales": [0.05, 0.5],
            "env_kwargs": _SHAPED,
            "eval": {"freq": 1_000_000, "episodes": 20},
        }
        for algo in ("mappo", "ippo")
    },
}
"""Per (algorithm, scenario) changes to `DEFAULTS`; a tier's variants (`random-failure`) take
their tier's unless they have their own."""


def hyperparams(
    algo: str, scenario: str, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The merged hyperparameters of `algo` on the preset `scenario`."""
    if algo not in DEFAULTS:
        raise UsageError(f"unknown algorithm {algo!r}{did_you_mean(algo, DEFAULTS)}")
    merged = copy.deepcopy(DEFAULTS[algo])
    preset = PRESETS.get((algo, scenario), PRESETS.get((algo, tier_of(scenario) or ""), {}))
    _merge(merged, copy.deepcopy(preset), algo)
    _merge(merged, copy.deepcopy(overrides or {}), algo)
    return merged


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """`["a.b=1", "c=[64, 64]"]` -> `{"a": {"b": 1}, "c": [64, 64]}` (values are JSON, else
    strings)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--hp {item!r}: expected KEY=VALUE")
        value = json_or_text(text, f"--hp {key}")
        node = out
        *parents, leaf = key.split(".")
        for i, part in enumerate(parents):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise UsageError(f"--hp {item!r}: {'.'.join(parents[: i + 1])} is given a value "
                                 "of its own, so it has no keys")  # fmt: skip
        node[leaf] = value
    return out


def scenario_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The `--set` overrides of parsed arguments, as scenario fields."""
    return parse_overrides(args.set or [])


def _merge(base: dict[str, Any], changes: dict[str, Any], where: str) -> None:
    for key, value in changes.items():
        if key not in base and where.split(".")[-1] not in FREE_FORM:
            hint = did_you_mean(key, list(base))
            raise UsageError(f"unknown hyperparameter {where}.{key}{hint}")
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merge(base[key], value, f"{where}.{key}")
        else:
            base[key] = value
