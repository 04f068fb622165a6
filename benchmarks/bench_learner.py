"""Env-steps/s of the learners against the batched world alone, in one run.

Rows, all on `open` (4 robots, twist actions) in one process:

* the env alone: `TransportVectorEnv` with B = 64 and 256 teams and uniformly random actions,
  `--steps` steps per block;
* `ppo-vec` (`training.learning.vector_ppo`): rollout + update of one iteration per block, at
  its defaults (SB3 PPO's sizes: B = 64 teams x 64 steps, 10 epochs of minibatches of 512) and
  its throughput settings (`THROUGHPUT`: B = 256 x 32 steps, 5 epochs), with 1 and 2 torch
  threads;
* SB3 PPO as `mrcap train --algo ppo` builds it (`BatchVecEnv`, `VecNormalize`), with the
  same rollout and minibatch sizes.

Every learner and env is built and warmed up (one iteration) first; then `--iterations`
rounds time one block of each in turn, so that the load of a shared machine drifts alike for
all, and each rate is the median of its blocks. Each learner's rate is printed as a ratio to
the env alone at the same B (random actions), with its own env-only rate (the time inside
`env.step`). Results go to a JSON file.

Usage: `python benchmarks/bench_learner.py [--iterations 7] [--steps 64]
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
from training.experiments.docs_tables import BENCH_LEARNER, learner_table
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


class EnvAlone:
    """The vector env with uniformly random actions; `block()` times `steps` steps."""

    def __init__(self, batch: int, steps: int) -> None:
        self.env = TransportVectorEnv(
            batch, SCENARIO, action_mode=ACTION_MODE, autoreset_mode="same_step"
        )
        self.env.reset(seed=0)
        self.rng = np.random.default_rng(0)
        self.batch, self.steps = batch, steps
        self.rates: list[float] = []
        self.block()
        self.rates.clear()

    def block(self) -> None:
        actions = self.rng.uniform(-1, 1, (self.steps, *self.env.action_space.shape))
        actions = actions.astype(np.float32)
        started = time.perf_counter()
        for action in actions:
            self.env.step(action)
        self.rates.append(self.batch * self.steps / (time.perf_counter() - started))


def _config(algo: str, hp: dict) -> dict:
    return {
        "algo": algo,
        "scenario": SCENARIO,
        "action_mode": ACTION_MODE,
        "seed": 0,
        "overrides": {},
        "hyperparams": hyperparams(algo, SCENARIO, hp),
    }


def _summary(rates: list[float], env_rates: list[float], shares: list[float]) -> dict:
    return {
        "train_steps_per_s": float(np.median(rates)),
        "env_only_steps_per_s": float(np.median(env_rates)),
        "env_time_share": float(np.median(shares)),
        "iteration_rates": rates,
    }


class LeanLearner:
    """`ppo-vec` with one setting's overrides; `block()` times one iteration."""

    def __init__(self, overrides: dict, threads: int) -> None:
        config = _config("ppo-vec", overrides)
        self.args = Args.from_hyperparams(config["hyperparams"])
        self.sizes = {key: getattr(self.args, key) for key in SIZES}
        self.threads = threads
        torch.set_num_threads(threads)
        self.learner = VectorPPO(make_env(config, self.args), self.args, 10**9, seed=0)
        self.learner.iterate()
        torch.set_num_threads(1)
        self.rates: list[float] = []
        self.env_rates: list[float] = []
        self.shares: list[float] = []

    def block(self) -> None:
        torch.set_num_threads(self.threads)
        t = self.learner.timing = type(self.learner.timing)()
        self.learner.iterate()
        torch.set_num_threads(1)
        learn = t.rollout_s + t.update_s
        self.rates.append(t.env_steps / learn)
        self.env_rates.append(t.env_steps / t.env_s)
        self.shares.append(t.env_s / learn)

    def result(self) -> dict:
        return {"threads": self.threads, **self.sizes, **_summary(
            self.rates, self.env_rates, self.shares)}  # fmt: skip


class SB3Learner:
    """SB3 PPO as `mrcap train --algo ppo` builds it, with a setting's sizes; `block()` times
    one rollout and its update (`learn` of one rollout)."""

    def __init__(self, sizes: dict) -> None:
        from training.learning.rl import _normalized, build_model, make_vec_env

        hp = parse_overrides(
            [
                f"n_envs={sizes['n_envs']}",
                f"algo_kwargs.n_steps={sizes['n_steps']}",
                f"algo_kwargs.batch_size={sizes['minibatch_size']}",
                f"algo_kwargs.n_epochs={sizes['n_epochs']}",
            ]
        )
        config = _config("ppo", hp)
        venv, self.timed = make_vec_env(config)
        self.model = build_model(config, _normalized(venv, config, None), None)
        self.sizes, self.rollout = sizes, sizes["n_envs"] * sizes["n_steps"]
        self.model.learn(total_timesteps=self.rollout)
        self.rates: list[float] = []
        self.env_rates: list[float] = []
        self.shares: list[float] = []

    def block(self) -> None:
        env_s, env_steps = self.timed.env_time_s, self.timed.env_steps
        started = time.perf_counter()
        self.model.learn(total_timesteps=self.rollout, reset_num_timesteps=False)
        learn = time.perf_counter() - started
        steps, env = self.timed.env_steps - env_steps, self.timed.env_time_s - env_s
        self.rates.append(steps / learn)
        self.env_rates.append(steps / env)
        self.shares.append(env / learn)

    def result(self) -> dict:
        return {**self.sizes, **_summary(self.rates, self.env_rates, self.shares)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=7, help="rounds of timed blocks")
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
    torch.set_num_threads(1)
    envs = {batch: EnvAlone(batch, args.steps) for batch in (64, 256)}
    lean = {(label, threads): LeanLearner(overrides, threads)
            for label, overrides in SETTINGS.items() for threads in (1, 2)}  # fmt: skip
    sb3 = {label: SB3Learner(lean[label, 1].sizes) for label in SETTINGS}
    timers = [*envs.values(), *lean.values(), *sb3.values()]
    for _ in range(args.iterations):  # alternating blocks: the machine's load drifts alike
        for timer in timers:
            timer.block()
    for batch, env in envs.items():
        results["env_alone"][str(batch)] = float(np.median(env.rates))
        print(f"env alone, B={batch}: {np.median(env.rates):,.0f} team-steps/s (random actions)")

    def report(name: str, row: dict) -> None:
        alone = results["env_alone"][str(row["n_envs"])]
        row["vs_env_alone"] = row["train_steps_per_s"] / alone
        print(
            f"{name}: {row['train_steps_per_s']:,.0f} env-steps/s = "
            f"{row['vs_env_alone']:.2f}x the env alone (its env.step alone "
            f"{row['env_only_steps_per_s']:,.0f}, {row['env_time_share']:.0%} of the time)",
            flush=True,
        )

    for (label, threads), timer in lean.items():
        row = {"label": label, **timer.result()}
        results["ppo_vec"].append(row)
        report(f"ppo-vec, {label}, {threads} thread(s)", row)
    for label, timer in sb3.items():
        row = {"label": label, **timer.result()}
        results["sb3_ppo"].append(row)
        report(f"SB3 PPO, {label}", row)
    for label in SETTINGS:
        ratio = lean[label, 1].result()["train_steps_per_s"] / sb3[label].result()[
            "train_steps_per_s"]  # fmt: skip
        results.setdefault("ppo_vec_vs_sb3", {})[label] = ratio
        print(f"{label}: ppo-vec {ratio:.2f}x SB3 PPO")
    results["machine"]["load_average_at_end"] = list(os.getloadavg())
    out = Path(args.out)
    write_json(out, results)
    print(learner_table(results))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
