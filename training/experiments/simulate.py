"""`mrcap simulate FILE`: one episode of a scenario, in the paper's pure simulation or on physics.

| `--world` | what runs | planner parameters |
|---|---|---|
| `kinematic` | `policies.kinematic.run.run_scenario`: point obstacles (the centres), the staged pivot/arc/translate motion of the scenario's formation and wheels, the straight reference | `kinematic_params`: the paper's |
| `physics` | the Pymunk world (`TransportEnv`) with the expert in closed loop (`run_episode`) | `planner_params`, as `mrcap evaluate` |

Both take the scenario's planner overrides (an MPC's in `planner.mpc`), and the planner of
`--policy` (`fg`, `mpc-c`, `mpc-p`, the MPCs optionally `:g` or `:gf`; every name of
`policies.planning.factory.PLANNERS`). The kinematic world is
`policies.kinematic.run.run_scenario`, the run a `mrcap sweep` trial and `mrcap bench` make;
its record has the per-episode keys of `mrcap evaluate` and `KINEMATIC_KEYS`. Kinematic
times are plan times k Ts, the planner's motion model; its optimisation time is the wall time
of the whole k-loop (the paper's measure, as in `mrcap bench`).
"""  # noqa: E501

from __future__ import annotations

from typing import Any

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.errors import UsageError
from mrcap_env.scenario.config import Scenario
from policies.catalog import make_policy
from policies.kinematic.run import KINEMATIC_KEYS, KinematicRun, kinematic_params, run_scenario
from policies.planning.factory import PLANNERS, method_choices, parse_method
from training.common.scenarios import check_planner
from training.experiments.rollout import Episode, run_episode

WORLDS = ("kinematic", "physics")
POLICIES = tuple(PLANNERS)
"""The `--policy` names: every centroid planner."""


def run_kinematic(scenario: Scenario, policy: str = "fg", *, seed: int = 0) -> KinematicRun:
    """One pure-simulation episode of `scenario` with the planner of `policy`
    (`policies.kinematic.run.run_scenario`, after checking the scenario's planner section).

    Args:
        scenario: The scenario; a random `layout` is drawn from `seed` as `TransportEnv`
            draws it at `reset(seed=seed)`.
        policy: `fg`, `mpc-c` or `mpc-p` (the MPCs optionally `:g` or `:gf`).
        seed: Seed of a random layout.
    """
    _check_policy(policy)
    check_planner(scenario)
    return run_scenario(scenario, policy, seed=seed)


def run_physics(
    scenario: Scenario, policy: str = "fg", *, seed: int = 0, mode: str = "paper",
    reference: str = "corridor",
) -> tuple[Episode, Any]:  # fmt: skip
    """One closed-loop episode of the expert with the planner of `policy` on the physics world.

    Returns:
        The episode (`run_episode`) and the policy.
    """
    _check_policy(policy)
    check_planner(scenario)
    env = TransportEnv(scenario)
    try:
        agent = make_policy(policy, scenario, mode=mode, reference=reference)
        return run_episode(env, agent, seed), agent
    finally:
        env.close()


# --------------------------------------------------------------------------- helpers


def _check_policy(policy: str) -> None:
    try:
        parse_method(policy)
    except ValueError:
        raise UsageError(f"--policy {policy!r}: choose {method_choices()}") from None


__all__ = ["KINEMATIC_KEYS", "KinematicRun", "kinematic_params", "run_kinematic", "run_physics"]
