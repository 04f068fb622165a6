"""The factor-graph expert in closed loop on every preset, both modes: metrics and time per step.

Usage: python benchmarks/bench_closed_loop.py [--seed 0] [--random-seeds 0 1 2]
[--settings paper fast] [--out docs/results/speed/closed_loop_steps.json]

Each fixed preset runs in both modes, and `random` (continuous mode) on the given seeds, once
per planner setting: `paper` (GTSAM's optimizer, the paper's solver) and `fast` (the same
graph on its banded normal equations, `FactorGraphParams.fast`). Prints a Markdown table of
the episode metrics and of the expert's time per step: its first step (the corridor search and
the first solve; the median of 5 fresh experts), its slowest later step and its mean over the
episode; writes them as JSON.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from tqdm import tqdm

from mrcap_env import PRESETS, make_scenario
from mrcap_env.envs.transport import TransportEnv
from policies.expert import FactorGraphExpert
from training.common.jsonio import write_json
from training.experiments.rollout import run_episode

SETTINGS = {"paper": {}, "fast": {"linear_solver": "BANDED_CHOLESKY"}}
"""Planner overrides of each setting, on top of the preset's own (`Scenario.planner`)."""

METRICS = (
    ("success", "success", None),
    ("distance_to_goal_m", "dist. to goal [m]", 4),
    ("avg_deviation_m", "avg deviation [m]", 3),
    ("max_inter_robot_error_m", "max inter-robot err. [m]", 4),
    ("path_length_m", "path [m]", 3),
    ("time_to_goal_s", "time to goal [s]", 1),
    ("collisions", "contacts", None),
    ("min_clearance_m", "min clearance [m]", 3),
    ("peak_joint_force_n", "peak joint force [N]", 1),
    ("optimization_time_s", "planner time [s]", 3),
)
"""The episode metrics of the closed-loop table in docs/expert.md."""
COLUMNS = (
    *METRICS,
    ("first_step_ms", "first step [ms]", 1),
    ("slowest_later_step_ms", "slowest later step [ms]", 2),
    ("mean_step_ms", "mean step [ms]", 3),
)


class TimedPolicy:
    """A policy whose calls are timed; everything else is the wrapped policy's."""

    def __init__(self, policy: FactorGraphExpert) -> None:
        self.policy = policy
        self.times: list[float] = []

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        started = time.perf_counter()
        action = self.policy(obs)
        self.times.append(time.perf_counter() - started)
        return action

    def __getattr__(self, name: str):
        return getattr(self.policy, name)


def first_step_ms(scenario, mode: str, seed: int, repeats: int) -> float:
    """Median time [ms] of a fresh expert's first step (corridor search and first solve)."""
    obs, _ = TransportEnv(scenario).reset(seed=seed)
    times = []
    for _ in range(repeats):
        policy = TimedPolicy(FactorGraphExpert(scenario, mode=mode))
        policy.reset(seed=seed)
        policy(obs)
        times.append(policy.times[0])
    return 1e3 * float(np.median(times))


def run(name: str, mode: str, setting: str, seed: int, repeats: int = 5) -> dict:
    """One episode's metrics and step times [ms]; the first step timed `repeats` times."""
    scenario = make_scenario(name, planner={**PRESETS[name].planner, **SETTINGS[setting]})
    policy = TimedPolicy(FactorGraphExpert(scenario, mode=mode))
    metrics = run_episode(TransportEnv(scenario), policy, seed=seed).metrics
    ms = 1e3 * np.array(policy.times)
    return {
        "scenario": name,
        "mode": mode,
        "setting": setting,
        "seed": seed,
        **{key: metrics[key] for key, _, _ in METRICS},
        "first_step_ms": first_step_ms(scenario, mode, seed, repeats),
        "slowest_later_step_ms": float(ms[1:].max()),
        "mean_step_ms": float(ms.mean()),
    }


def cell(value: object, digits: int | None) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if digits is None:
        return str(value)
    return f"{value:.{digits}f}" if math.isfinite(value) else "–"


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
        cells += [cell(r[key], digits) for key, _, digits in COLUMNS]
        print("| " + " | ".join(cells) + " |")
    command = "python benchmarks/bench_closed_loop.py " + " ".join(
        [f"--seed {args.seed}", "--random-seeds", *map(str, args.random_seeds)]
    )
    write_json(args.out, {"command": command, "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
