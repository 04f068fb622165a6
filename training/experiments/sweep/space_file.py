"""Space files of `mrcap sweep`: YAML or JSON read into a `SweepSpace`, with clear errors.

A space file (YAML or JSON) names the method, the world, the scenarios and seeds, the swept
parameters, the acceptance rule and the objective. Every mistake raises :class:`SpaceError`
naming the file and the key. Parsing is pure: nothing runs here.

```yaml
name: table2-fg
method: fg                      # fg | mpc-c | mpc-p, the MPCs optionally ":g" or ":gf"
world: kinematic                # kinematic (the paper's pure simulation) | physics
scenarios: [paper-exp1]         # presets, paper-exp1 / paper-exp2, or scenario files
seeds: 1                        # n (seeds 0..n-1) or a list
sampler: grid                   # grid | {kind: random, samples: 100, seed: 0}
parameters:
  planner:                      # FactorGraphParams fields (mpc: MPCParams, scenario: Scenario,
    sigma_obstacle: [0.03, 0.1, 0.3]        # reward: RewardWeights); a list: grid values
    sigma_state: {times: [1, 1, 0.447], logspace: [0.1, 1.0, 3]}  # scalar x vector
    tolerance: {fields: [relative_error_tol, absolute_error_tol, error_tol],
                values: [0.01, 0.1]}        # one value set on several fields
    N: 20                       # a scalar: fixed, not swept
accept:                         # every rule holds on every run of a parameter set
  distance_to_goal_m: "< 0.06"
  optimization_time_s: "<= 0.080"
objective: {metric: avg_deviation_m, mode: min}   # mean over the runs of a parameter set
```

Domains: a list or ``{values: [...]}``; ``{linspace: [lo, hi, n]}``, ``{logspace: [lo, hi, n]}``
(the end values themselves, not exponents); random sampling only: ``{uniform: [lo, hi]}``,
``{log_uniform: [lo, hi]}``, ``{int_uniform: [lo, hi]}`` (inclusive). ``times`` multiplies a
scalar by a vector (for σ triples), ``fields`` sets several fields to one value.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.inputs import MAX_SPACE_BYTES, read_input_text
from mrcap_env.scenario.config import RewardWeights, Scenario
from mrcap_env.scenario.files import load_json, load_yaml
from policies.planning.factory import PLANNERS, canonical_method, method_choices
from policies.planning.mpc_params import MPCParams
from policies.planning.params import FactorGraphParams
from training.experiments.sweep.space import (
    MAX_TRIALS,
    OPS,
    Domain,
    Objective,
    Rule,
    SpaceError,
    SweepSpace,
)

GROUPS: dict[str, type] = {
    "planner": FactorGraphParams,
    "mpc": MPCParams,
    "scenario": Scenario,
    "reward": RewardWeights,
}
"""Parameter groups and the dataclass whose fields each may set."""
MPC_MATCHED = ("N", "Ts", "system_radius", "safety_radius")
"""MPC fields taken from the factor-graph parameters (`MPCParams.matching`): set them in
``planner``."""
METHODS = tuple(PLANNERS)
"""The planners a sweep can tune (`policies.planning.factory.PLANNERS`)."""
WORLDS = ("kinematic", "physics")
TOP_KEYS = (
    "name",
    "description",
    "method",
    "world",
    "scenarios",
    "seeds",
    "sampler",
    "parameters",
    "accept",
    "objective",
    "policy",
    "plot",
)
GRID_KINDS = ("values", "linspace", "logspace")
RANDOM_KINDS = ("uniform", "log_uniform", "int_uniform")


class _Loader(yaml.SafeLoader):
    """A SafeLoader that reads ``1e-3`` as a number (YAML 1.2; PyYAML's 1.1 reads text)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def load_space(path: str | Path, metric_keys: Sequence[str] | None = None) -> SweepSpace:
    """Read and check a space file (``.yaml``, ``.yml`` or ``.json``).

    Args:
        path: The space file.
        metric_keys: Metric names the rules and the objective may use; None skips the check.

    Raises:
        SpaceError: Naming the file and the key, for every problem found at parse time.
    """
    path = Path(path)
    if not path.exists():
        raise SpaceError(f"space file {path} does not exist")
    try:
        text = read_input_text(path, "space file", MAX_SPACE_BYTES)
    except UsageError as error:
        raise SpaceError(str(error)) from None
    try:
        if path.suffix == ".json":
            data = load_json(text, str(path))
        else:
            data = load_yaml(text, str(path), _Loader)
    except json.JSONDecodeError as error:
        raise SpaceError(
            f"{path}: not valid JSON at line {error.lineno}, column {error.colno}: {error.msg}"
        ) from None
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = error.problem or error.context or "cannot parse"
        raise SpaceError(f"{path}: not valid YAML{where}: {problem}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise SpaceError(f"{path}: cannot read: {' '.join(str(error).split())}") from None
    return parse_space(data, path, metric_keys)


def parse_space(
    data: Any, source: str | Path = "<space>", metric_keys: Sequence[str] | None = None
) -> SweepSpace:
    """Check a space given as a mapping (what :func:`load_space` reads); see there."""
    where = _Where(str(source))
    if not isinstance(data, dict):
        raise where.error("", f"must be a mapping of {', '.join(TOP_KEYS)}, got {_kind(data)}")
    where.known("", data, TOP_KEYS)
    method = _method(where, data.get("method", "fg"))
    world = where.choice("world", data.get("world", "kinematic"), WORLDS)
    scenarios = _scenarios(where, data.get("scenarios"))
    seeds = _seeds(where, data.get("seeds", 1))
    sampler, samples, sampler_seed = _sampler(where, data.get("sampler", "grid"))
    domains, fixed = _parameters(where, data.get("parameters") or {}, method, sampler)
    keys = None if metric_keys is None else tuple(metric_keys)
    accept = _accept(where, data.get("accept") or {}, keys)
    objective = _objective(where, data.get("objective", {}), keys)
    space = SweepSpace(
        name=str(data.get("name") or Path(str(source)).stem),
        source=Path(str(source)),
        description=str(data.get("description", "")),
        method=method,
        world=world,
        scenarios=scenarios,
        seeds=seeds,
        sampler=sampler,
        samples=samples,
        sampler_seed=sampler_seed,
        domains=domains,
        fixed=fixed,
        accept=accept,
        objective=objective,
        policy=_policy(where, data.get("policy") or {}, world),
        plot=_plot(where, data.get("plot") or {}, keys),
    )
    if not space.parameter_sets():
        raise where.error("parameters", "the space is empty (a domain without values?)")
    return space


class _Where:
    """Builds error messages that name the file and the key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, key: str, message: str) -> SpaceError:
        return SpaceError(f"{self.source}: {key + ': ' if key else ''}{message}")

    def known(self, key: str, data: Mapping[str, Any], allowed: Sequence[str]) -> None:
        for name in data:
            if name not in allowed:
                hint = did_you_mean(name, allowed, list_known=True)
                where = f"{key}.{name}" if key else str(name)
                raise self.error(where, f"unknown key{hint}")

    def choice(self, key: str, value: Any, allowed: Sequence[str]) -> str:
        if value not in allowed:
            raise self.error(key, f"must be one of {', '.join(allowed)}, got {value!r}")
        return str(value)


def _kind(value: Any) -> str:
    return type(value).__name__ if value is not None else "nothing"


def _method(where: _Where, value: Any) -> str:
    if not isinstance(value, str):
        raise where.error("method", f"must be a string such as 'fg' or 'mpc-c:g', got {value!r}")
    try:
        return canonical_method(value.lower())
    except ValueError:
        raise where.error("method", f"must be {method_choices()}, got {value!r}") from None


def _scenarios(where: _Where, value: Any) -> tuple[str, ...]:
    if value is None:
        raise where.error("scenarios", "required: a list of preset names or scenario files")
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not items or not all(isinstance(s, str) for s in items):
        raise where.error("scenarios", f"must be a non-empty list of names, got {value!r}")
    if len(set(items)) != len(items):
        raise where.error("scenarios", f"lists a scenario twice: {items}")
    return tuple(items)


def _seeds(where: _Where, value: Any) -> tuple[int, ...]:
    if _is_int(value):
        if value < 1:
            raise where.error("seeds", f"a count must be >= 1, got {value}")
        if value > MAX_TRIALS:
            raise where.error(
                "seeds", f"a count must be <= {MAX_TRIALS:,} (MAX_TRIALS), got {value}"
            )
        return tuple(range(value))
    if isinstance(value, list) and value and all(_is_int(s) and s >= 0 for s in value):
        if len(set(value)) != len(value):
            raise where.error("seeds", f"lists a seed twice: {value}")
        return tuple(value)
    raise where.error("seeds", f"must be a count >= 1 or a list of seeds >= 0, got {value!r}")


def _sampler(where: _Where, value: Any) -> tuple[str, int, int]:
    if isinstance(value, str):
        value = {"kind": value}
    if not isinstance(value, dict):
        raise where.error(
            "sampler", f"must be 'grid' or {{kind: random, samples: N}}, got {value!r}"
        )
    where.known("sampler", value, ("kind", "samples", "seed"))
    kind = where.choice("sampler.kind", value.get("kind", "grid"), ("grid", "random"))
    samples, seed = value.get("samples", 0), value.get("seed", 0)
    if kind == "random" and not (_is_int(samples) and samples >= 1):
        raise where.error("sampler.samples", f"random sampling needs a count >= 1, got {samples!r}")
    if kind == "random" and samples > MAX_TRIALS:
        raise where.error(
            "sampler.samples", f"must be <= {MAX_TRIALS:,} (MAX_TRIALS), got {samples}"
        )
    if kind == "grid" and "samples" in value:
        raise where.error("sampler.samples", "only for kind: random (a grid takes every point)")
    if not _is_int(seed):
        raise where.error("sampler.seed", f"must be an integer, got {seed!r}")
    return kind, int(samples), int(seed)


def _parameters(
    where: _Where, data: Any, method: str, sampler: str
) -> tuple[tuple[Domain, ...], dict[str, dict[str, Any]]]:
    if not isinstance(data, dict):
        raise where.error("parameters", f"must be a mapping of groups, got {_kind(data)}")
    where.known("parameters", data, tuple(GROUPS))
    if "mpc" in data and method == "fg":
        raise where.error("parameters.mpc", "only for method mpc-c or mpc-p")
    domains: list[Domain] = []
    fixed: dict[str, dict[str, Any]] = {}
    for group, entries in data.items():
        key = f"parameters.{group}"
        if not isinstance(entries, dict) or not entries:
            raise where.error(key, f"must be a non-empty mapping of fields, got {entries!r}")
        allowed = tuple(f.name for f in dataclasses.fields(GROUPS[group]))
        if group == "scenario":
            allowed = tuple(f for f in allowed if f not in ("reward", "planner", "name"))
        for name, spec in entries.items():
            domain = _domain(where, f"{key}.{name}", group, str(name), spec, sampler)
            for field in domain.fields:
                _check_field(where, f"{key}.{name}", group, field, allowed)
            if domain.kind == "fixed":
                fixed.setdefault(group, {}).update(domain.resolve(domain.values[0]))
            else:
                domains.append(domain)
    return tuple(domains), fixed


def _check_field(where: _Where, key: str, group: str, field: str, allowed: Sequence[str]) -> None:
    if group == "mpc" and field in MPC_MATCHED:
        raise where.error(key, f"MPC {field} follows the factor graph's; set planner.{field}")
    if group == "mpc" and field in ("form", "algorithm"):
        raise where.error(key, "the MPC form and algorithm come from `method`")
    if field not in allowed:
        hint = did_you_mean(field, allowed)
        raise where.error(key, f"{GROUPS[group].__name__} has no field {field!r}{hint}")


def _domain(where: _Where, key: str, group: str, name: str, spec: Any, sampler: str) -> Domain:
    """One parameter entry: a scalar (fixed), a list (grid values) or a mapping."""
    base = {"name": f"{group}.{name}", "group": group, "fields": (name,)}
    if not isinstance(spec, dict):
        if isinstance(spec, list):
            return _values_domain(where, key, base, spec)
        return Domain(**base, kind="fixed", values=(spec,))
    options = dict(spec)
    fields = options.pop("fields", None)
    if fields is not None:
        if not (isinstance(fields, list) and fields and all(isinstance(f, str) for f in fields)):
            raise where.error(f"{key}.fields", f"must be a list of field names, got {fields!r}")
        base["fields"] = tuple(fields)
    times = options.pop("times", None)
    if times is not None:
        if not (isinstance(times, list) and times and all(_is_number(t) for t in times)):
            raise where.error(f"{key}.times", f"must be a list of numbers, got {times!r}")
        base["times"] = tuple(float(t) for t in times)
    kinds = [k for k in options if k in GRID_KINDS + RANDOM_KINDS]
    where.known(key, options, GRID_KINDS + RANDOM_KINDS)
    if len(kinds) != 1:
        raise where.error(
            key,
            f"needs exactly one of {', '.join(GRID_KINDS + RANDOM_KINDS)}, got {kinds or 'none'}",
        )
    kind, args = kinds[0], options[kinds[0]]
    if kind == "values":
        if not isinstance(args, list):
            raise where.error(f"{key}.values", f"must be a list, got {args!r}")
        return _values_domain(where, key, base, args)
    if kind in GRID_KINDS:
        return _values_domain(where, key, base, _spaced(where, f"{key}.{kind}", kind, args))
    if sampler == "grid":
        raise where.error(
            key, f"{kind} is for random sampling; a grid needs values, linspace or logspace"
        )
    return Domain(**base, kind=kind, bounds=_bounds(where, f"{key}.{kind}", kind, args))


def _values_domain(where: _Where, key: str, base: dict[str, Any], values: list) -> Domain:
    if not values:
        raise where.error(key, "an empty list of values")
    if base.get("times") is not None and not all(_is_number(v) for v in values):
        raise where.error(key, f"with `times` the values must be numbers, got {values!r}")
    frozen = tuple(tuple(v) if isinstance(v, list) else v for v in values)
    return Domain(**base, kind="values", values=frozen)


def _spaced(where: _Where, key: str, kind: str, args: Any) -> list[float]:
    if not (
        isinstance(args, list)
        and len(args) == 3
        and all(_is_number(a) for a in args)
        and _is_int(args[2])
        and args[2] >= 1
    ):
        raise where.error(key, f"must be [low, high, count >= 1], got {args!r}")
    low, high, count = float(args[0]), float(args[1]), int(args[2])
    if count > MAX_TRIALS:
        raise where.error(key, f"{count:,} points is above the {MAX_TRIALS:,} trials a sweep "
                          "may list (MAX_TRIALS)")  # fmt: skip
    if kind == "logspace":
        if not (low > 0 and high > 0):
            raise where.error(key, f"logspace needs positive end values, got {args!r}")
        points = np.geomspace(low, high, count)
    else:
        points = np.linspace(low, high, count)
    return [float(f"{p:.12g}") for p in points]  # 0.1 stays 0.1 in the CSV


def _bounds(where: _Where, key: str, kind: str, args: Any) -> tuple[float, float]:
    if not (isinstance(args, list) and len(args) == 2 and all(_is_number(a) for a in args)):
        raise where.error(key, f"must be [low, high], got {args!r}")
    low, high = float(args[0]), float(args[1])
    if not low <= high:
        raise where.error(key, f"needs low <= high, got {args!r}")
    if kind == "log_uniform" and low <= 0:
        raise where.error(key, f"log_uniform needs low > 0, got {args!r}")
    if kind == "int_uniform" and not all(_is_int(a) for a in args):
        raise where.error(key, f"int_uniform needs integer bounds, got {args!r}")
    return low, high


def _accept(where: _Where, data: Any, keys: tuple[str, ...] | None) -> tuple[Rule, ...]:
    if not isinstance(data, dict):
        raise where.error("accept", f'must map metrics to rules such as "< 0.06", got {data!r}')
    rules = []
    for metric, text in data.items():
        key = f"accept.{metric}"
        _check_metric(where, key, metric, keys)
        rule = str(text).strip() if isinstance(text, str | int | float) else ""
        op = next((o for o in OPS if rule.startswith(o)), None)
        threshold = _number(rule[len(op) :]) if op else None
        if op is None or threshold is None:
            raise where.error(
                key,
                f'must be a comparison such as "< 0.06" or "<= 0.08" '
                f"(ops {' '.join(OPS)}), got {text!r}",
            )
        rules.append(Rule(metric, op, threshold))
    return tuple(rules)


def _objective(where: _Where, data: Any, keys: tuple[str, ...] | None) -> Objective:
    if not isinstance(data, dict):
        raise where.error("objective", f"must be {{metric: NAME, mode: min|max}}, got {data!r}")
    where.known("objective", data, ("metric", "mode"))
    objective = Objective(**data)
    _check_metric(where, "objective.metric", objective.metric, keys)
    where.choice("objective.mode", objective.mode, ("min", "max"))
    return objective


def _policy(where: _Where, data: Any, world: str) -> dict[str, str]:
    if not isinstance(data, dict):
        raise where.error("policy", f"must be a mapping, got {data!r}")
    if data and world != "physics":
        raise where.error("policy", "only for world: physics (the expert's controller)")
    where.known("policy", data, ("mode", "reference"))
    out = {"mode": data.get("mode", "paper"), "reference": data.get("reference", "corridor")}
    where.choice("policy.mode", out["mode"], ("paper", "continuous"))
    where.choice("policy.reference", out["reference"], ("corridor", "straight"))
    return out if world == "physics" else {}


def _plot(where: _Where, data: Any, keys: tuple[str, ...] | None) -> tuple[str, str]:
    if not isinstance(data, dict):
        raise where.error("plot", f"must be {{x: METRIC, y: METRIC}}, got {data!r}")
    where.known("plot", data, ("x", "y"))
    x = data.get("x", "optimization_time_s")
    y = data.get("y", "distance_to_goal_m")
    _check_metric(where, "plot.x", x, keys)
    _check_metric(where, "plot.y", y, keys)
    return str(x), str(y)


def _check_metric(where: _Where, key: str, metric: Any, keys: tuple[str, ...] | None) -> None:
    if keys is not None and metric not in keys:
        hint = did_you_mean(metric, keys, list_known=True)
        raise where.error(key, f"unknown metric {metric!r}{hint}")


def _number(text: str) -> float | None:
    text = text.strip().lower()
    if text in ("true", "false"):
        return float(text == "true")
    try:
        return float(text)
    except ValueError:
        return None


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


__all__ = ["GROUPS", "MPC_MATCHED", "load_space", "parse_space"]
