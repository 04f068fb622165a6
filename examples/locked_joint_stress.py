"""Payload-joint force in steady, aligned translation, with and without a slip beforehand.

Usage: `python examples/locked_joint_stress.py [--scenario open] [--slip-steps 10]
[--traction coulomb|slip]`.

Two runs of the twist action mode from the same start: both end with the same constant
translation along the robots' heading. The second first commands a rotation for a few
control periods, which the robots, all facing one way, cannot follow without their tyres
slipping. Prints, at the end of each run, the payload-joint force, the largest distance of a
robot from its attachment point, the spread of the robots' headings and the payload's speed
against the commanded one. With `--traction slip` the tyres push in proportion to their
slip instead of sticking, and the stress of the second run relaxes.
"""

from __future__ import annotations

import argparse

import numpy as np

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.config import TRACTIONS


def run(scenario: str, slip_steps: int, traction: str, steps: int = 300) -> None:
    env = TransportEnv(scenario, action_mode="twist", traction=traction)
    env.reset(seed=0)
    heading = env.state.payload_pose[2]
    translate = np.array([0.3 * np.cos(heading), 0.3 * np.sin(heading), 0.0], np.float32)
    rotate = np.array([*translate[:2], 0.5], np.float32)
    forces = []
    for k in range(steps):
        _, _, _, _, info = env.step(rotate if k < slip_steps else translate)
        forces.append(info["max_joint_force"])
    state = env.state
    spread = np.ptp(np.unwrap(state.robot_poses[:, 2]))
    speed = np.hypot(*state.payload_twist[:2])
    commanded = np.hypot(*(translate[:2] * env.twist_scale[:2]))
    tail = np.array(forces[-100:])
    print(f"{slip_steps:>3} rotation steps first: joint force over the last 100 steps "
          f"{tail.min():.2f}-{tail.max():.2f} N; pin error {1e3 * state.joint_error.max():.3f} mm; "
          f"heading spread {spread:.1e} rad; payload "
          f"speed {speed:.4f} m/s (commanded {commanded:.4f})")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="open")
    p.add_argument("--slip-steps", type=int, default=10)
    p.add_argument("--traction", default="coulomb", choices=TRACTIONS)
    args = p.parse_args()
    run(args.scenario, 0, args.traction)
    run(args.scenario, args.slip_steps, args.traction)


if __name__ == "__main__":
    main()
