"""One trial of `mrcap sweep`: a parameter set on one scenario and seed, in one world.

Each world runs what `mrcap simulate` runs on the same scenario file, so the best parameters
written by the sweep reproduce its numbers there:

| world | what runs | planner parameters | time metric |
|---|---|---|---|
| ``kinematic`` | the paper's pure simulation (`policies.kinematic.run.run_scenario`, as `mrcap simulate`), obstacle centres only | `policies.kinematic.run.kinematic_params` (the paper's) | the whole k-loop (the paper's measure) |
| ``physics`` | the closed-loop expert on `mrcap/Transport-v0` (`training.experiments.rollout.run_episode`) | `policies.expert.planner_params` | the planner calls |

Scenario entries: ``paper-exp1`` and ``paper-exp2`` are the paper's pure-simulation layouts
(point obstacles, the code's 0.6 m square of four robots), which `mrcap bench` also runs; any
other entry is a preset name or a scenario file. The trial's planner values go into the
scenario's planner section, its ``mpc`` values into that section's ``mpc`` mapping, its scenario
and reward values into the scenario; the planner is then built from the scenario as `mrcap
simulate` builds it (`policies.planning.factory.scenario_planner`): an MPC takes Table II's
column for the method, the ``mpc`` values, and N, Ts and the radii of the factor graph's
parameters. Every metric comes from `mrcap_env.metrics.episode`.
Building a trial (:func:`prepare`) is cheap and runs in the driver for every parameter set
before anything is launched, so a bad value is an error at once; running it
(:func:`run_trial`) happens on a worker.
"""  # noqa: E501

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from mrcap_env.envs.transport import REWARD_TERMS, TransportEnv
from mrcap_env.metrics.spec import world_keys
from mrcap_env.scenario.config import Scenario, with_overrides
from mrcap_env.scenario.files import scenario_from_dict
from mrcap_env.scenario.presets import PRESETS, make_scenario
from policies.expert import PlannerExpert, planner_params
from policies.kinematic.pure_simulation import EXP1, EXP2, KinematicScenario, square_formation
from policies.kinematic.run import kinematic_disturbance, kinematic_params, run_scenario
from policies.planning.factory import scenario_planner
from policies.planning.mpc_params import MPCParams
from policies.planning.params import MPC_SECTION, FactorGraphParams
from policies.planning.protocol import Planner
from training.common.scenarios import read_scenario
from training.experiments.rollout import run_episode
from training.experiments.sweep.space import SpaceError, SweepSpace, Trial

PAPER_LAYOUTS: dict[str, KinematicScenario] = {"paper-exp1": EXP1, "paper-exp2": EXP2}
"""The paper's pure-simulation layouts, by scenario entry (with the code's square formation)."""

KINEMATIC_KEYS: tuple[str, ...] = world_keys("kinematic")
"""Metrics of a kinematic trial: the scalar keys of a `mrcap simulate --world kinematic` record,
then the planner calls' summed time and iterations."""
PHYSICS_KEYS: tuple[str, ...] = world_keys("physics")
"""Metrics of a physics trial: `run_episode`'s, the episode return under the trial's reward
weights, and each reward term summed unweighted."""
METRIC_KEYS = {"kinematic": KINEMATIC_KEYS, "physics": PHYSICS_KEYS}


@dataclass(frozen=True)
class Setup:
    """Everything a trial runs with, built from the space and the trial."""

    scenario: Scenario
    """With the trial's scenario and reward values, and its planner and MPC values in
    ``planner``."""
    method: str
    """The planner (`policies.planning.factory.PLANNERS`), e.g. ``fg`` or ``mpc-c:g``."""
    fg: FactorGraphParams
    """The factor graph's parameters (an MPC takes N, Ts and the radii from them)."""
    mpc: MPCParams | None
    """The MPC's parameters; None for the factor graph."""

    def planner(self) -> Planner:
        """A fresh planner of the trial."""
        return scenario_planner(self.method, self.scenario, self.fg)


def paper_layout(entry: str) -> Scenario:
    """A paper layout as a scenario (point obstacles, the code's 0.6 m square of 4 robots)."""
    layout = PAPER_LAYOUTS[entry]
    formation = [[float(r), round(float(p), 9)] for r, p in square_formation(4)]
    data = {
        "name": entry,
        "start": list(layout.start),
        "goal": list(layout.goal),
        "obstacles": [list(o) for o in layout.obstacles],
        "robots": {"formation": formation},
    }
    return scenario_from_dict(data, origin=entry)


def base_scenario(space: SweepSpace, entry: str) -> Scenario:
    """The scenario of an entry: a paper layout, a preset, or a scenario file.

    Raises:
        SpaceError: The entry is none of these, or the file is invalid.
    """
    if entry in PAPER_LAYOUTS:
        return paper_layout(entry)
    if entry in PRESETS:
        return make_scenario(entry)
    path = space.scenario_path(entry)
    if not path.is_file():
        known = ", ".join([*PAPER_LAYOUTS, *sorted(PRESETS)])
        raise SpaceError(
            f"{space.source}: scenarios: {entry!r} is neither a scenario ({known}) "
            f"nor a file ({path} does not exist)"
        )
    try:
        return read_scenario(str(path))
    except ValueError as error:
        raise SpaceError(f"{space.source}: scenarios: {error}") from None


def prepare(space: SweepSpace, trial: Trial, base: Scenario) -> Setup:
    """Build the scenario and the planner parameters of a trial (ValueError if bad).

    The planner values go into the scenario's ``planner`` section, so the planner parameters
    are built as `mrcap simulate` builds them: `kinematic_params` (the paper's) in the
    kinematic world, `planner_params` (as `mrcap evaluate`) in the physics world.
    """
    o = trial.overrides
    changes = dict(o.get("scenario", {}))
    if o.get("reward"):
        changes["reward"] = dataclasses.replace(base.reward, **o["reward"])
    if o.get("planner") or o.get("mpc"):
        changes["planner"] = {**base.planner, **o.get("planner", {})}
        if o.get("mpc"):
            changes["planner"][MPC_SECTION] = {**base.planner.get(MPC_SECTION, {}), **o["mpc"]}
    scenario = with_overrides(base, **changes) if changes else base
    if space.world == "kinematic":
        fg = kinematic_params(scenario)
        kinematic_disturbance(scenario, fg)  # raises if the pure simulation cannot apply it
    else:
        fg = planner_params(scenario)
    params = scenario_planner(space.method, scenario, fg).params  # raises on a bad MPC value
    mpc = params if isinstance(params, MPCParams) else None
    return Setup(scenario=scenario, method=space.method, fg=fg, mpc=mpc)


def validate(space: SweepSpace, trials: list[Trial]) -> None:
    """Build every trial once, so a bad value fails before anything runs.

    Raises:
        SpaceError: Naming the parameter set and the problem.
    """
    bases = {entry: base_scenario(space, entry) for entry in space.scenarios}
    seen: set[tuple[str, str]] = set()
    for trial in trials:
        if (trial.config_id, trial.scenario) in seen:
            continue
        seen.add((trial.config_id, trial.scenario))
        try:
            prepare(space, trial, bases[trial.scenario])
        except (ValueError, TypeError) as error:
            raise SpaceError(
                f"{space.source}: parameter set {trial.values} on {trial.scenario}: {error}"
            ) from None


_BASES: dict[tuple[str, str, int | None], Scenario] = {}
"""Base scenarios by (space file, entry, file time), built once per process by `run_trial`."""


def run_trial(space: SweepSpace, trial: Trial) -> dict[str, Any]:
    """Run one trial; its metrics (keys :data:`METRIC_KEYS` of the world) and solver statuses.

    Solver failures are data (counted in ``solver_failures``); anything else raises.
    """
    path = space.scenario_path(trial.scenario)
    stamp = path.stat().st_mtime_ns if path.is_file() else None  # an edited file is reread
    key = (str(space.source), trial.scenario, stamp)
    if key not in _BASES:  # a worker runs many trials of the same few scenarios
        _BASES[key] = base_scenario(space, trial.scenario)
    setup = prepare(space, trial, _BASES[key])
    if space.world == "kinematic":
        return _kinematic(setup, trial.seed)
    return _physics(setup, space.policy, trial.seed)


# --------------------------------------------------------------------------- kinematic


def _kinematic(setup: Setup, seed: int) -> dict[str, Any]:
    """The run of `mrcap simulate --world kinematic`: its record's :data:`KINEMATIC_KEYS`
    and the planner statuses."""
    record = run_scenario(setup.scenario, setup.method, seed=seed, params=setup.fg).record
    return {**{key: record[key] for key in KINEMATIC_KEYS}, "statuses": record["statuses"]}


# --------------------------------------------------------------------------- physics


class _ReturnEnv(TransportEnv):
    """`TransportEnv` that sums the reward and each unweighted reward term over an episode."""

    def reset(self, *args: Any, **kwargs: Any) -> Any:
        self.episode_return = 0.0
        self.term_sums = dict.fromkeys(REWARD_TERMS, 0.0)
        return super().reset(*args, **kwargs)

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = super().step(action)
        self.episode_return += reward
        for name in REWARD_TERMS:
            self.term_sums[name] += info[f"reward_{name}"]
        return obs, reward, terminated, truncated, info


def _physics(setup: Setup, policy: dict[str, str], seed: int) -> dict[str, Any]:
    """One closed-loop episode of the expert (driving the trial's planner), as `mrcap simulate`
    runs it, on an env that also sums the reward."""
    env = _ReturnEnv(setup.scenario)
    try:
        expert = PlannerExpert(
            setup.scenario,
            mode=policy["mode"],  # type: ignore[arg-type]
            reference=policy["reference"],  # type: ignore[arg-type]
            params=setup.fg,
            planner=setup.planner(),
        )
        episode = run_episode(env, expert, seed)
    finally:
        env.close()
    out = {key: episode.metrics.get(key, math.nan) for key in PHYSICS_KEYS}
    out["episode_return"] = env.episode_return
    out.update({f"return_{name}": value for name, value in env.term_sums.items()})
    out["statuses"] = {k: v for k, v in sorted(expert.stats.items()) if isinstance(v, int)}
    return out


__all__ = [
    "KINEMATIC_KEYS",
    "METRIC_KEYS",
    "PAPER_LAYOUTS",
    "PHYSICS_KEYS",
    "Setup",
    "base_scenario",
    "paper_layout",
    "prepare",
    "run_trial",
    "validate",
]
