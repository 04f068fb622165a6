"""The largest payload-joint force at every env step of a policy's episodes, summarised.

Usage: `python examples/joint_force_per_step.py --policy bc:runs/bc-random-twist --seeds 0 1
[--scenario random] [--action-mode twist] [--traction slip] [--slip-damping 300]`. Prints, per
seed, the steps, success and the mean, median, 90th percentile and largest of
`info["reward_joint_stress"]` [N].
"""

from __future__ import annotations

import argparse

import numpy as np

import policies.baselines  # noqa: F401  (registers random, zero)
import policies.learned.loaders  # noqa: F401  (registers bc:, dagger:, ppo:, ...)
from mrcap_env import make_scenario
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.config import TRACTIONS
from policies.catalog import make_policy


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", required=True)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--scenario", default="random")
    p.add_argument("--action-mode", default="twist")
    p.add_argument("--traction", default="coulomb", choices=TRACTIONS)
    p.add_argument("--slip-damping", type=float, default=300.0, help="N s/m, slip tyres only")
    args = p.parse_args()
    scenario = make_scenario(args.scenario, traction=args.traction, slip_damping=args.slip_damping)
    env = TransportEnv(scenario, action_mode=args.action_mode)
    policy = make_policy(args.policy, scenario, action_mode=args.action_mode)
    for seed in args.seeds:
        obs, info = env.reset(seed=seed)
        policy.reset(seed)
        forces = []
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            forces.append(abs(info["reward_joint_stress"]))
            done = terminated or truncated
        f = np.array(forces)
        print(f"seed {seed}: {len(f)} steps, success {info['is_success']}, joint force mean "
              f"{f.mean():.2f} N, median {np.median(f):.2f}, p90 {np.quantile(f, 0.9):.2f}, "
              f"max {f.max():.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
