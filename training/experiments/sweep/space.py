"""The parameter space of `mrcap sweep`: swept domains, trials, the acceptance rule, the objective.

A :class:`SweepSpace` (read from a space file by `space_file.load_space`) lists its trials:
every parameter set (the grid of its domains in file order, or seeded random draws) on every
scenario and seed. A trial is identified by a hash of what it runs, so a resumed
sweep can tell which trials are done. Nothing runs here.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrcap_env.errors import UsageError

OPS: dict[str, Callable[[Any, Any], bool]] = {
    "<=": operator.le,
    ">=": operator.ge,
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    ">": operator.gt,
}


MAX_TRIALS = 100_000
"""Most trials a sweep runs without ``--force`` (a trial takes 0.05-10 s per core here)."""


class SpaceError(UsageError):
    """A space file that cannot be used; the message names the file and the key."""


# --------------------------------------------------------------------------- parts


@dataclass(frozen=True)
class Domain:
    """One swept parameter: its column name, the fields it sets and its values.

    Attributes:
        name: Column name, ``group.key`` (e.g. ``planner.sigma_state``).
        group: One of :data:`GROUPS`.
        fields: Fields of the group's dataclass that receive the value.
        kind: ``values`` (grid and random) or a random-only kind (:data:`RANDOM_KINDS`).
        values: Grid values (``values`` kind).
        bounds: (low, high) of a random-only kind.
        times: Vector the scalar value multiplies, or None.
    """

    name: str
    group: str
    fields: tuple[str, ...]
    kind: str
    values: tuple[Any, ...] = ()
    bounds: tuple[float, float] = (math.nan, math.nan)
    times: tuple[float, ...] | None = None

    def sample(self, rng: np.random.Generator) -> Any:
        """One random value (uniform over the grid values for a ``values`` domain)."""
        low, high = self.bounds
        if self.kind == "values":
            return self.values[int(rng.integers(len(self.values)))]
        if self.kind == "uniform":
            return float(rng.uniform(low, high))
        if self.kind == "log_uniform":
            return float(math.exp(rng.uniform(math.log(low), math.log(high))))
        return int(rng.integers(int(low), int(high) + 1))

    def resolve(self, value: Any) -> dict[str, Any]:
        """Field values of the group's dataclass for a swept value."""
        if self.times is not None:  # 12 digits: 0.316 × 0.447 is written 0.141252
            value = tuple(float(f"{float(value) * t:.12g}") for t in self.times)
        return {field: value for field in self.fields}


@dataclass(frozen=True)
class Rule:
    """An acceptance rule ``metric op threshold`` on one run's metrics."""

    metric: str
    op: str
    threshold: float

    def __call__(self, metrics: Mapping[str, Any]) -> bool:
        value = metrics.get(self.metric)
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return False
        return bool(OPS[self.op](float(value), self.threshold))

    def __str__(self) -> str:
        return f"{self.metric} {self.op} {self.threshold:g}"


@dataclass(frozen=True)
class Objective:
    """Mean of ``metric`` over a parameter set's runs, minimised or maximised."""

    metric: str = "avg_deviation_m"
    mode: str = "min"

    def better(self, a: float, b: float) -> bool:
        """Whether objective value a beats b (NaN never beats anything)."""
        if math.isnan(a):
            return False
        return math.isnan(b) or (a < b if self.mode == "min" else a > b)

    def __str__(self) -> str:
        return f"{self.mode} mean {self.metric}"


@dataclass(frozen=True)
class Trial:
    """One run: a parameter set on one scenario and seed.

    Attributes:
        trial_id: Hash of method, world, overrides, scenario and seed; what ``--resume`` skips.
        config_id: Hash of method, world and overrides; groups a parameter set's runs.
        values: Swept value of each domain, by column name.
        overrides: Group → field → value, fixed and swept, as passed to the dataclasses.
        scenario: Scenario entry as written in the space file.
        seed: Episode seed.
    """

    trial_id: str
    config_id: str
    values: dict[str, Any]
    overrides: dict[str, dict[str, Any]]
    scenario: str
    seed: int


# --------------------------------------------------------------------------- the space


@dataclass(frozen=True, kw_only=True)
class SweepSpace:
    """A parsed space file (see the module docstring for the format)."""

    name: str
    source: Path
    """The space file; scenario files are resolved relative to its folder."""
    method: str = "fg"
    """``fg``, ``mpc-c[:g|:gf]`` or ``mpc-p[:g|:gf]``."""
    world: str = "kinematic"
    scenarios: tuple[str, ...] = ()
    seeds: tuple[int, ...] = (0,)
    sampler: str = "grid"
    samples: int = 0
    """Number of random parameter sets (random sampler)."""
    sampler_seed: int = 0
    domains: tuple[Domain, ...] = ()
    fixed: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    """Group → field → value set in every parameter set."""
    accept: tuple[Rule, ...] = ()
    objective: Objective = dataclasses.field(default_factory=Objective)
    policy: dict[str, str] = dataclasses.field(default_factory=dict)
    """Physics world: the expert's ``mode`` and ``reference``."""
    plot: tuple[str, str] = ("optimization_time_s", "distance_to_goal_m")
    description: str = ""

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names of the swept parameters, in file order."""
        return tuple(d.name for d in self.domains)

    @property
    def trial_count(self) -> int:
        """Trials the space lists (parameter sets × scenarios × seeds), duplicates included;
        counted without listing them."""
        sets = (
            math.prod(len(d.values) for d in self.domains)
            if self.sampler == "grid"
            else (self.samples if self.domains else 1)
        )
        return sets * len(self.scenarios) * len(self.seeds)

    def parameter_sets(self) -> list[dict[str, Any]]:
        """Swept values of every parameter set: the grid in file order, or seeded draws."""
        if not self.domains:
            return [{}]
        if self.sampler == "grid":
            grid = itertools.product(*(d.values for d in self.domains))
            return [dict(zip(self.columns, point, strict=True)) for point in grid]
        rng = np.random.default_rng(self.sampler_seed)
        return [{d.name: d.sample(rng) for d in self.domains} for _ in range(self.samples)]

    def overrides(self, values: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
        """Group → field → value for one parameter set: the fixed values, then the swept."""
        out = {group: dict(fields) for group, fields in self.fixed.items()}
        for domain in self.domains:
            out.setdefault(domain.group, {}).update(domain.resolve(values[domain.name]))
        return out

    def trials(self) -> list[Trial]:
        """Every run of the sweep (parameter sets × scenarios × seeds), duplicates dropped."""
        trials: dict[str, Trial] = {}
        for values in self.parameter_sets():
            overrides = self.overrides(values)
            config = {
                "method": self.method,
                "world": self.world,
                "policy": self.policy,
                "overrides": overrides,
            }
            config_id = _digest(config)
            for scenario in self.scenarios:
                for seed in self.seeds:
                    trial_id = _digest({**config, "scenario": scenario, "seed": seed})
                    trials.setdefault(
                        trial_id, Trial(trial_id, config_id, values, overrides, scenario, seed)
                    )
        return list(trials.values())

    def accepted(self, runs: Sequence[Mapping[str, Any]]) -> bool:
        """Whether every rule holds on every run (no rule: every parameter set is accepted)."""
        return bool(runs) and all(rule(run) for run in runs for rule in self.accept)

    def scenario_path(self, entry: str) -> Path:
        """A scenario entry as a path, relative to the space file's folder."""
        path = Path(entry).expanduser()
        return path if path.is_absolute() else self.source.parent / path


def _digest(data: Any) -> str:
    text = json.dumps(data, sort_keys=True, default=_json_default)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON-serialisable: {value!r}")


__all__ = ["MAX_TRIALS", "OPS", "Domain", "Objective", "Rule", "SpaceError", "SweepSpace", "Trial"]
