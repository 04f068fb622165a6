"""The factor-graph expert in closed loop on every preset, both modes: metrics and time per step.

Usage: python benchmarks/bench_closed_loop.py [--seed 0] [--random-seeds 0 1 2]
[--settings paper fast] [--out docs/results/speed/closed_loop_steps.json]

Each fixed preset runs in both modes, and `random` (continuous mode) on the given seeds, once
per planner setting: `paper` (GTSAM's optimizer, the paper's solver) and `fast` (the same
graph on its banded normal equations, `FactorGraphParams.fast`). Prints a Markdown table of
the episode metrics and of the expert's time per step: its first step (the corridor search and
the first solve; the median of 5 fresh experts) and the corridor search's part of it, its
slowest later step and its mean over the episode; writes them as JSON.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from tqdm import tqdm

from mrcap_env import PRESETS, make_scenario
from mrcap_env.envs.transport import TransportEnv
from policies.expert import PlannerExpert
from training.common.jsonio import write_json
from training.experiments.docs_tables import CLOSED_LOOP_COLUMNS, closed_loop_cell
from training.experiments.rollout import run_episode

SETTINGS = {"paper": {}, "fast": {"linear_solver": "BANDED_CHOLESKY"}}
"""Planner overrides of each setting, on top of the preset's own (`Scenario.planner`)."""

COLUMNS = (
    *CLOSED_LOOP_COLUMNS,
    ("first_step_ms", "first step [ms]", ".1f"),
    ("first_corridor_ms", "of which the corridor [ms]", ".1f"),
    ("slowest_later_step_ms", "slowest later step [ms]", ".2f"),
    ("mean_step_ms", "mean step [ms]", ".3f"),
)
"""The closed-loop table's columns (docs/expert.md), then the expert's step times."""


class TimedPolicy:
    """A policy whose calls are timed; everything else is the wrapped policy's."""

    def __init__(self, policy: PlannerExpert) -> None:
        self.policy = policy
        self.times: list[float] = []

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        started = time.perf_counter()
        action = self.policy(obs)
        self.times.append(time.perf_counter() - started)
        return action

    def __getattr__(self, name: str):
        return getattr(self.policy, name)


def first_step_ms(scenario, mode: str, seed: int, repeats: int) -> dict[str, float]:
    """Median times [ms] of a fresh expert's first step (the corridor search and the first
    solve) and of its corridor search alone."""
    obs, _ = TransportEnv(scenario).reset(seed=seed)
    times, corridor = [], []
    for _ in range(repeats):
        policy = TimedPolicy(PlannerExpert(scenario, mode=mode))
        policy.reset(seed=seed)
        policy(obs)
        times.append(policy.times[0])
        corridor.append(policy.stats["corridor_time_s"])
    return {
        "first_step_ms": 1e3 * float(np.median(times)),
        "first_corridor_ms": 1e3 * float(np.median(corridor)),
    }


def run(name: str, mode: str, setting: str, seed: int, repeats: int = 5) -> dict:
    """One episode's metrics and step times [ms]; the first step timed `repeats` times."""
    scenario = make_scenario(name, planner={**PRESETS[name].planner, **SETTINGS[setting]})
    policy = TimedPolicy(PlannerExpert(scenario, mode=mode))
    metrics = run_episode(TransportEnv(scenario), policy, seed=seed).metrics
    ms = 1e3 * np.array(policy.times)
    return {
        "scenario": name,
        "mode": mode,
        "setting": setting,
        "seed": seed,
        **{key: metrics[key] for key, _, _ in CLOSED_LOOP_COLUMNS},
        **first_step_ms(scenario, mode, seed, repeats),
        "slowest_later_step_ms": float(ms[1:].max()),
        "mean_step_ms": float(ms.mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="seed of the fixed presets")
    parser.add_argument("--random-seeds", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=SETTINGS)
    parser.add_argument("--out", default="docs/results/speed/closed_loop_steps.json")
    args = parser.parse_args()
    fixed = [name for name in PRESETS if name != "random"]
    runs = [(name, mode, args.seed) for name in fixed for mode in ("paper", "continuous")]
    runs += [("random", "continuous", seed) for seed in args.random_seeds]
    rows = [
        run(name, mode, setting, seed)
        for name, mode, seed in tqdm(runs, desc="closed loop")
        for setting in args.settings
    ]
    header = ["scenario", "mode", "seed", "setting"] + [label for _, label, _ in COLUMNS]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        cells = [r["scenario"], r["mode"], str(r["seed"]), r["setting"]]
        cells += [closed_loop_cell(r[key], fmt) for key, _, fmt in COLUMNS]
        print("| " + " | ".join(cells) + " |")
    command = "python benchmarks/bench_closed_loop.py " + " ".join(
        [f"--seed {args.seed}", "--random-seeds", *map(str, args.random_seeds)]
    )
    write_json(args.out, {"command": command, "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
