"""Env-steps/s of the learners against the batched world alone, in one run.

Rows, all on `open` (4 robots, twist actions) in one process:

* the env alone: `TransportVectorEnv` with B = 64 and 256 teams and uniformly random actions
  (the median of 3 blocks);
* `ppo-vec` (`training.learning.vector_ppo`): rollout + update, over `--iterations`
  iterations after one of warm-up, at its defaults (SB3 PPO's sizes: B = 64 teams x 64 steps,
  10 epochs of minibatches of 512) and its throughput settings (`THROUGHPUT`: B = 256 x 32
  steps, 5 epochs), with 1 and 2 torch threads;
* SB3 PPO as `mrcap train --algo ppo` builds it (`BatchVecEnv`, `VecNormalize`), with the
  same rollout and minibatch sizes, over the same number of iterations after one of warm-up.

Each learner's rate is printed as a ratio to the env alone at the same B (random actions), and
its own env-only rate (the time inside `env.step`) is given too. Results go to a JSON file.

Usage: `python benchmarks/bench_learner.py [--iterations 3] [--steps 64]
[--out docs/results/speed/bench_learner.json]`.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

from mrcap_env.envs.vector import TransportVectorEnv
from training.common.jsonio import write_json
from training.common.provenance import provenance
from training.experiments.docs_tables import BENCH_LEARNER, bench_learner
from training.learning.hyperparams import hyperparams, parse_overrides
from training.learning.vector_ppo import VectorPPO, make_env
from training.learning.vector_ppo_args import THROUGHPUT, Args

SCENARIO, ACTION_MODE = "open", "twist"
SETTINGS = {
    "defaults": {},
    "throughput": parse_overrides(THROUGHPUT),
}
"""`ppo-vec`'s defaults (the sizes of SB3 PPO's) and its throughput settings; both learners
are timed with each setting's rollout and minibatch sizes."""
SIZES = ("n_envs", "n_steps", "minibatch_size", "n_epochs")


def time_env(batch: int, steps: int) -> float:
    """Team-steps/s of the vector env with random actions (median of 3 blocks)."""
    env = TransportVectorEnv(batch, SCENARIO, action_mode=ACTION_MODE, autoreset_mode="same_step")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (4 * steps, *env.action_space.shape)).astype(np.float32)
    for action in actions[:3]:
        env.step(action)
    rates = []
    for block in range(3):
        started = time.perf_counter()
        for action in actions[block * steps : (block + 1) * steps]:
            env.step(action)
        rates.append(batch * steps / (time.perf_counter() - started))
    env.close()
    return float(np.median(rates))


def _config(algo: str, hp: dict) -> dict:
    return {
        "algo": algo,
        "scenario": SCENARIO,
        "action_mode": ACTION_MODE,
        "seed": 0,
        "overrides": {},
        "hyperparams": hyperparams(algo, SCENARIO, hp),
    }


def time_vector_ppo(overrides: dict, iterations: int, threads: int) -> dict:
    """`ppo-vec`'s env-steps/s over `iterations` after one warm-up iteration."""
    torch.set_num_threads(threads)
    config = _config("ppo-vec", overrides)
    args = Args.from_hyperparams(config["hyperparams"])
    sizes = {key: getattr(args, key) for key in SIZES}
    env = make_env(config, args)
    learner = VectorPPO(env, args, total_timesteps=10**9, seed=0)
    learner.iterate()
    learner.timing = type(learner.timing)()
    for _ in range(iterations):
        learner.iterate()
    env.close()
    t = learner.timing
    learn = t.rollout_s + t.update_s
    return {
        "threads": threads,
        **sizes,
        "steps": t.env_steps,
        "train_steps_per_s": t.env_steps / learn,
        "env_only_steps_per_s": t.env_steps / t.env_s,
        "env_time_share": t.env_s / learn,
        "update_share": t.update_s / learn,
    }


def time_sb3(sizes: dict, iterations: int) -> dict:
    """SB3 PPO's env-steps/s (as `mrcap train --algo ppo` builds it) after one warm-up."""
    from training.learning.rl import _normalized, build_model, make_vec_env

    torch.set_num_threads(1)
    hp = parse_overrides(
        [
            f"n_envs={sizes['n_envs']}",
            f"algo_kwargs.n_steps={sizes['n_steps']}",
            f"algo_kwargs.batch_size={sizes['minibatch_size']}",
            f"algo_kwargs.n_epochs={sizes['n_epochs']}",
        ]
    )
    config = _config("ppo", hp)
    venv, timed = make_vec_env(config)
    model = build_model(config, _normalized(venv, config, None), None)
    rollout = sizes["n_envs"] * sizes["n_steps"]
    model.learn(total_timesteps=rollout)
    env_s, env_steps = timed.env_time_s, timed.env_steps
    started = time.perf_counter()
    model.learn(total_timesteps=iterations * rollout, reset_num_timesteps=False)
    learn = time.perf_counter() - started
    model.get_env().close()
    steps = timed.env_steps - env_steps
    return {
        **sizes,
        "steps": steps,
        "train_steps_per_s": steps / learn,
        "env_only_steps_per_s": steps / (timed.env_time_s - env_s),
        "env_time_share": (timed.env_time_s - env_s) / learn,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=3, help="timed iterations per learner")
    p.add_argument("--steps", type=int, default=64, help="env steps per block of the env alone")
    p.add_argument("--out", default=f"docs/results/{BENCH_LEARNER}")
    args = p.parse_args()
    results: dict = {
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_at_start": list(os.getloadavg()),
            "python": platform.python_version(),
            "torch": torch.__version__,
        },
        "settings": {"scenario": SCENARIO, "action_mode": ACTION_MODE, **vars(args)},
        "git": provenance()["git"],
        "env_alone": {},
        "ppo_vec": [],
        "sb3_ppo": [],
    }
    for batch in (64, 256):
        rate = time_env(batch, args.steps)
        results["env_alone"][str(batch)] = rate
        print(f"env alone, B={batch}: {rate:,.0f} team-steps/s (random actions)", flush=True)

    def report(name: str, row: dict) -> None:
        alone = results["env_alone"][str(row["n_envs"])]
        row["vs_env_alone"] = row["train_steps_per_s"] / alone
        print(
            f"{name}: {row['train_steps_per_s']:,.0f} env-steps/s = "
            f"{row['vs_env_alone']:.2f}x the env alone (its env.step alone "
            f"{row['env_only_steps_per_s']:,.0f}, {row['env_time_share']:.0%} of the time)",
            flush=True,
        )

    for label, overrides in SETTINGS.items():
        for threads in (1, 2):
            row = {"label": label, **time_vector_ppo(overrides, args.iterations, threads)}
            results["ppo_vec"].append(row)
            report(f"ppo-vec, {label}, {threads} thread(s)", row)
        sizes = {key: row[key] for key in SIZES}
        row = {"label": label, **time_sb3(sizes, args.iterations)}
        results["sb3_ppo"].append(row)
        report(f"SB3 PPO, {label}", row)
    for label in SETTINGS:
        lean = next(r for r in results["ppo_vec"] if r["label"] == label and r["threads"] == 1)
        sb3 = next(r for r in results["sb3_ppo"] if r["label"] == label)
        print(f"{label}: ppo-vec {lean['train_steps_per_s'] / sb3['train_steps_per_s']:.1f}x SB3")
    results["machine"]["load_average_at_end"] = list(os.getloadavg())
    out = Path(args.out)
    write_json(out, results)
    print(bench_learner(out.parent.parent))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
