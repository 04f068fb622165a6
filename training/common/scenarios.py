"""Scenario files and presets, read and checked, planner parameters included.

The planner parameters of a file are checked here, by building the planner's parameters
(`policies.expert.planner_params`), since the env layer that reads the file knows no planner.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario.config import Scenario, with_overrides
from mrcap_env.scenario.files import SUFFIXES, ScenarioFileError, StepDisturbance, load_scenario
from mrcap_env.scenario.presets import PRESETS, make_scenario
from policies.expert import planner_params
from policies.planning.params import MPC_SECTION, FactorGraphParams


def _check_mpc(section: object) -> None:
    """`planner.mpc` must be a mapping of `MPCParams` fields."""
    from policies.planning.mpc_params import MPCParams

    if not isinstance(section, dict):
        raise ValueError(f"planner.mpc: expected a mapping of MPC parameters, got {section!r}")
    known = [f.name for f in dataclasses.fields(MPCParams)]
    for key in section:
        if key not in known:
            raise UsageError(f"planner.mpc.{key}: unknown MPC parameter{did_you_mean(key, known)}")


def check_planner(scenario: Scenario) -> FactorGraphParams:
    """The planner parameters of `scenario` (`planner_params`), or a ValueError naming the key.

    Unknown keys get the closest parameter suggested; a value of the wrong type is refused
    before the planner's own validation runs; a disturbance's plan step must be < N.
    """
    known = [f.name for f in dataclasses.fields(FactorGraphParams)]
    defaults = FactorGraphParams()
    for key, value in scenario.planner.items():
        if key == MPC_SECTION:
            _check_mpc(value)
            continue
        if key not in known:
            hint = did_you_mean(key, known)  # case ignored: N and Ts are capitalised
            raise UsageError(f"planner.{key}: unknown planner parameter{hint}")
        kind = _wrong_kind(value, getattr(defaults, key))
        if kind:
            raise ValueError(f"planner.{key}: expected {kind}, got {value!r}")
    try:
        params = planner_params(scenario)
    except ValueError as error:  # its messages start with the parameter's name
        raise ValueError(f"planner.{error}") from None
    check_planner_size(params.N, scenario.n_robots, len(scenario.obstacles),
                       int(getattr(params, "max_iterations", 0)))  # fmt: skip
    for event in scenario.events:
        if isinstance(event, StepDisturbance) and event.step >= params.N:
            raise ValueError(f"disturbance.step={event.step}: must be < planner N={params.N}")
    return params


MAX_PLANNER_N = 1000
"""Largest planning horizon N [steps]: a run replans N times over a horizon of up to N steps,
so its time grows with N^2 (about 1.5 s at N = 200 here, minutes at N = 1000)."""
MAX_PLAN_SIZE = 200_000
"""Largest N x (robots + obstacles) [factors or variables]: the memory of one plan (the MPC
holds every robot's states, the factor graph one factor per state and obstacle)."""
MAX_ITERATIONS = 100_000
"""Largest `max_iterations` of the planner's solver."""


def check_planner_size(n: int, robots: int, obstacles: int, iterations: int = 0) -> None:
    """Refuse a planner whose memory or time would explode, before it is built.

    Raises:
        UsageError: Naming the field and the limit.
    """
    if n > MAX_PLANNER_N:
        raise UsageError(f"planner.N={n}: must be <= {MAX_PLANNER_N} (MAX_PLANNER_N: the run's "
                         "time grows with N^2)")  # fmt: skip
    size = n * (robots + obstacles)
    if size > MAX_PLAN_SIZE:
        raise UsageError(f"planner.N={n} with {robots} robots and {obstacles} obstacles: "
                         f"N x (robots + obstacles) = {size:,} is above {MAX_PLAN_SIZE:,} "
                         "(MAX_PLAN_SIZE)")  # fmt: skip
    if iterations > MAX_ITERATIONS:
        raise UsageError(f"planner.max_iterations={iterations}: must be <= {MAX_ITERATIONS}")


def read_scenario(spec: str, checks: str | None = None) -> Scenario:
    """A scenario file, planner included, checked; or a preset name if no such file exists.

    `checks` is the `Scenario.checks` of a file that sets none, or of a preset (None: physical).

    Raises:
        ScenarioFileError: The file is invalid (the message names the file and the field), or
            `spec` is neither a file nor a preset.
    """
    path = Path(spec)
    if not path.exists() and spec in PRESETS:
        return make_scenario(spec) if checks is None else make_scenario(spec, checks=checks)
    if not path.exists() and path.suffix.lower() not in SUFFIXES:
        hint = did_you_mean(spec, list(PRESETS), list_known=True)
        raise ScenarioFileError(
            f"unknown scenario {spec!r} ({spec}: no such scenario file or preset){hint}"
        )
    scenario = load_scenario(path, checks=checks)
    try:
        check_planner(scenario)
    except ValueError as error:
        raise ScenarioFileError(f"{path}: {error}") from None
    return scenario


def scenario_from(spec: str, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """`read_scenario(spec)` (a preset name or a scenario file) with field overrides."""
    scenario = read_scenario(spec)
    return with_overrides(scenario, **dict(overrides)) if overrides else scenario


def _wrong_kind(value: Any, default: Any) -> str | None:
    """What `value` should be, like the default `default`; None if it is of that kind."""
    if isinstance(default, bool):
        return None if isinstance(value, bool) else "true or false"
    if isinstance(default, int):
        ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
        return None if ok else "an integer"
    if isinstance(default, float):
        return None if _real(value) else "a number"
    if isinstance(default, tuple):
        ok = isinstance(value, tuple) and all(_real(v) for v in value)
        return None if ok else f"a list of {len(default)} numbers"
    if isinstance(default, str):
        return None if isinstance(value, str) else "text"
    return None


def _real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


__all__ = ["check_planner", "check_planner_size", "read_scenario", "scenario_from"]
