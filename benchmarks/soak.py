"""Soak test (a script, not a CI test): many `random` episodes with the expert.

Reports exceptions (expected: none), solver failures, success rate, contacts and the growth
of the process's resident memory between the first and the last tenth of the run.

Usage: python benchmarks/soak.py [--episodes 1000] [--mode continuous] [--seed 0]
"""

from __future__ import annotations

import argparse
import gc
import resource
import traceback

import numpy as np
from tqdm import tqdm

from mrcap_env import make_scenario
from mrcap_env.envs.transport import TransportEnv
from policies.expert import PlannerExpert
from training.experiments.rollout import run_episode


def rss_mib() -> float:
    """Current resident set size [MiB] (Linux /proc), or peak RSS elsewhere."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--mode", choices=("paper", "continuous"), default="continuous")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scenario = make_scenario("random")
    env = TransportEnv(scenario)
    expert = PlannerExpert(scenario, mode=args.mode)
    errors, success, contacts, failures, plans, memory = [], 0, 0, 0, 0, []
    for i in tqdm(range(args.episodes), desc="soak", unit="ep"):
        try:
            m = run_episode(env, expert, seed=args.seed + i).metrics
        except Exception:  # noqa: BLE001 - the soak counts every exception
            errors.append((args.seed + i, traceback.format_exc(limit=3)))
            continue
        success += m["success"]
        contacts += m["collisions"] > 0
        failures += m["solver_failures"]
        plans += m["solver_plans"]
        gc.collect()
        memory.append(rss_mib())
    tenth = max(1, len(memory) // 10)
    growth = np.mean(memory[-tenth:]) - np.mean(memory[:tenth]) if memory else float("nan")
    n = args.episodes
    print(f"episodes {n}, mode {args.mode}, seeds {args.seed}..{args.seed + n - 1}")
    print(f"exceptions          {len(errors)}")
    print(f"success rate        {success / n:.3f}")
    print(f"episodes w/ contact {contacts}")
    print(f"solver failures     {failures} of {plans} plans")
    print(
        f"RSS first/last 10%  {np.mean(memory[:tenth]):.1f} / {np.mean(memory[-tenth:]):.1f} MiB "
        f"(growth {growth:+.1f} MiB)"
    )
    for seed, text in errors[:5]:
        print(f"--- seed {seed}\n{text}")


if __name__ == "__main__":
    main()
