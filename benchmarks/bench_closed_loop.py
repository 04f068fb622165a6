"""The factor-graph expert in closed loop on every preset, both modes: a Markdown table.

Usage: python benchmarks/bench_closed_loop.py [--seed 0]
"""

from __future__ import annotations

import argparse
import math

from tqdm import tqdm

from mrcap_env import PRESETS, make_scenario
from mrcap_env.envs.transport import TransportEnv
from policies.expert import FactorGraphExpert
from training.experiments.rollout import run_episode

COLUMNS = (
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


def cell(value: object, digits: int | None) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if digits is None:
        return str(value)
    return f"{value:.{digits}f}" if math.isfinite(value) else "–"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = []
    runs = [
        (name, mode) for name in PRESETS if name != "random" for mode in ("paper", "continuous")
    ]
    for name, mode in tqdm(runs, desc="closed loop"):
        scenario = make_scenario(name)
        metrics = run_episode(
            TransportEnv(scenario), FactorGraphExpert(scenario, mode=mode), seed=args.seed
        ).metrics
        rows.append([name, mode] + [cell(metrics[key], d) for key, _, d in COLUMNS])
    header = ["scenario", "mode"] + [label for _, label, _ in COLUMNS]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
