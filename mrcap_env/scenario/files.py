"""Scenario files: YAML or JSON read into the same validated `Scenario` as the presets.

One schema, in SI units (m, kg, s, rad). A key of the file is a `Scenario` field of the same
name, except for the few that a hand-written file (`examples/my-slalom.yaml`) groups or
shortens:

| key | value |
|---|---|
| `name` | text; default: the file's stem |
| `start`, `goal` | `[x, y]` or `[x, y, heading]` [m, m, rad]; `goal` is required unless `layout` is set |
| `obstacles` | a list of `[x, y]` (radius `POINT_OBSTACLE_RADIUS`) or `[x, y, radius]` [m] |
| `robots` | `count`, `formation` (a name of `formations.NAMES`, or `[R_i, psi_i]` per robot [m, rad]; `count` defaults to its length) and any `RobotSpec` field |
| `planner` | planner parameters, passed through; the policies layer checks them |
| `disturbance` | a mapping or a list of them: `dx`, `dy` [m], `impulse` [N s], and `step` (pure simulation: after the motion of that plan step) and/or `time` [s] (physics) |
| `failure` | a mapping or a list of them: `time` [s], `robot`, `mode` (`detach`, `unpowered`) |
| `layout` | `RandomLayout` fields (`{}`: its defaults); null or absent: none |
| `reward` | `RewardWeights` fields |
| `noise` | `Noise` fields, or a name of `NOISE_PRESETS` (`vicon`, `gazebo`) |
| any other `Scenario` field | its value, e.g. `time_limit: 600.0` |

A disturbance given only a `step` happens on the physics world at `plan_step_time(step,
planner.Ts)`. Unknown keys, wrong types and invalid values raise `ScenarioFileError`, one line
naming the file and the field. `dump_scenario` writes the form `load_scenario` reads.
"""  # noqa: E501

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import os
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario.config import (
    NOISE_PRESETS,
    Disturbance,
    Noise,
    RandomLayout,
    RewardWeights,
    RobotFailure,
    RobotSpec,
    Scenario,
    resolve_noise,
)
from mrcap_env.scenario.field_docs import POINT_OBSTACLE_RADIUS, comment

SUFFIXES = (".yaml", ".yml", ".json")
"""File name endings of scenario files (`.json` is read as JSON, the others as YAML)."""

_GROUPED = ("start", "goal", "obstacles", "n_robots", "formation", "robot", "events", "layout",
            "reward", "planner", "noise")  # fmt: skip
_PLAIN = tuple(f.name for f in dataclasses.fields(Scenario) if f.name not in _GROUPED)
"""Scenario fields that appear in a file under their own name with their own type."""
KEYS = ("name", "start", "goal", "obstacles", "robots", "planner", "disturbance", "failure",
        *(k for k in _PLAIN if k != "name"), "layout", "reward", "noise")  # fmt: skip
"""Top-level keys of a scenario file, in the order `dump_scenario` writes them."""
_ROBOT_KEYS = ("count", "formation", *(f.name for f in dataclasses.fields(RobotSpec)))
_DISTURBANCE_KEYS = ("step", "time", "dx", "dy", "impulse")
_FAILURE_KEYS = ("time", "robot", "mode")


class ScenarioFileError(UsageError):
    """A scenario file that cannot be read or is invalid; the one-line message names the field."""


@dataclass(frozen=True, kw_only=True)
class StepDisturbance(Disturbance):
    """A `Disturbance` that also names a plan step, for the pure kinematic simulation.

    The pure simulation shifts every robot by (dx, dy) after the motion of plan step `step`; the
    physics world shifts the team at `time`.
    """

    step: int
    """Plan step k (0 <= k < N) after whose motion the pure simulation applies the shift."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.step, bool) or not isinstance(self.step, int) or self.step < 0:
            raise ValueError(f"disturbance.step={self.step!r}: must be an integer >= 0")


def plan_step_time(step: int, Ts: float) -> float:
    """Nominal end of the motion of plan step `step`, (step + 1) Ts [s] (Ts in s)."""
    return (step + 1) * Ts


def plan_step_at(time: float, Ts: float) -> int:
    """The plan step whose nominal motion, (k Ts, (k + 1) Ts] [s], holds `time` (0 at t = 0).

    The inverse of `plan_step_time`: a disturbance given only a `time` happens after this
    step in the pure simulation.
    """
    return max(0, math.ceil(time / Ts - 1e-9) - 1)


# --------------------------------------------------------------------------- reading


def load_scenario(source: str | os.PathLike[str], *, checks: str | None = None) -> Scenario:
    """Read a scenario file (YAML, or JSON for `.json`) or scenario text into a `Scenario`.

    Args:
        source: A path, or YAML/JSON text (a string holding a newline, ``": "`` or starting
            with ``{``).
        checks: `Scenario.checks` where the file sets none (None: the default, physical).

    Raises:
        ScenarioFileError: The file cannot be read or parsed, or a field is missing, unknown
            (with the closest key suggested), of the wrong type or invalid.
    """
    if isinstance(source, str) and _is_text(source):
        text, origin, stem, as_json = source, "scenario text", None, False
    else:
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            reason = getattr(error, "strerror", None) or str(error)
            raise ScenarioFileError(f"{path}: cannot read the scenario file ({reason})") from None
        origin, stem, as_json = str(path), path.stem, path.suffix.lower() == ".json"
    data = _parse(text, origin, as_json)
    if checks is not None and isinstance(data, dict) and "checks" not in data:
        data = {**data, "checks": checks}
    return scenario_from_dict(data, origin=origin, default_name=stem)


def scenario_from_dict(
    data: Any, *, origin: str = "scenario", default_name: str | None = None
) -> Scenario:
    """Build a `Scenario` from a parsed scenario file (see the module docstring for the keys).

    Args:
        data: The parsed file: a mapping of the keys in `KEYS`.
        origin: Where it came from, the start of every error message.
        default_name: The name when the file gives none (default `Scenario`'s).

    Raises:
        ScenarioFileError: As `load_scenario`.
    """
    try:
        return _build(data, default_name)
    except ScenarioFileError as error:
        raise ScenarioFileError(f"{origin}: {error}") from None
    except ValueError as error:  # the config dataclasses' own validation
        raise ScenarioFileError(f"{origin}: {_file_names(str(error))}") from None


def scenario_from_mapping(data: Mapping[str, Any]) -> Scenario:
    """Build a `Scenario` from a plain mapping, as `scenario=` of the envs accepts it.

    Two forms: a scenario file's data (`scenario_from_dict`, the schema of this module), or
    every field of a `Scenario` as `dataclasses.asdict` gives them, with tuples possibly turned
    into lists (what a JSON round trip of a Gymnasium `EnvSpec` holding a `Scenario` yields).
    The second form is recognised by having exactly the `Scenario` field names as keys.

    Raises:
        ScenarioFileError: As `load_scenario`, for either form.
    """
    fields = {f.name for f in dataclasses.fields(Scenario)}
    if set(data) != fields:
        return scenario_from_dict(dict(data), origin="scenario mapping")
    try:
        return _from_fields(data)
    except (TypeError, ValueError) as error:
        raise ScenarioFileError(f"scenario mapping (Scenario fields): {error}") from None


def _from_fields(data: Mapping[str, Any]) -> Scenario:
    values = dict(data)
    for key in ("start", "goal", "payload_size"):
        if values[key] is not None:
            values[key] = tuple(float(v) for v in values[key])
    values["obstacles"] = tuple(tuple(float(v) for v in o) for o in values["obstacles"])
    if not isinstance(values["formation"], str):
        values["formation"] = tuple(tuple(float(v) for v in p) for p in values["formation"])
    values["robot"] = RobotSpec(**values["robot"])
    values["reward"] = RewardWeights(**values["reward"])
    values["planner"] = {k: _tuples(v) for k, v in values["planner"].items()}
    if values["layout"] is not None:
        values["layout"] = RandomLayout(**{k: _tuples(v) for k, v in values["layout"].items()})
    events: list[Disturbance | RobotFailure] = []
    for event in values["events"]:
        item = {k: _tuples(v) for k, v in event.items()}
        if "robot" in item:
            events.append(RobotFailure(**item))
        else:
            events.append((StepDisturbance if "step" in item else Disturbance)(**item))
    values["events"] = tuple(events)
    if isinstance(values.get("noise"), Mapping):
        values["noise"] = resolve_noise(dict(values["noise"]))
    return Scenario(**values)


def _is_text(source: str) -> bool:
    return "\n" in source or ": " in source or source.lstrip().startswith("{")


MAX_DOCUMENT_NODES = 1_000_000
"""Largest file a reader expands [values], aliases counted at every use: a few lines of YAML
anchors can stand for billions of values."""
MAX_DOCUMENT_DEPTH = 64
"""Deepest nesting of lists and mappings a file may have."""


def check_document(root: yaml.Node, origin: str) -> None:
    """Refuse a composed YAML document that expands beyond `MAX_DOCUMENT_NODES` values, nests
    deeper than `MAX_DOCUMENT_DEPTH` or holds an alias to itself; before anything is built.

    Raises:
        UsageError: Naming `origin` and the limit.
    """
    sizes: dict[int, tuple[int, int]] = {}
    open_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        children = _children(node)
        if done:
            open_nodes.discard(key)
            inner = [sizes[id(c)] for c in children]
            size = 1 + sum(n for n, _ in inner)
            depth = 1 + max((d for _, d in inner), default=0)
            if size > MAX_DOCUMENT_NODES:
                raise UsageError(f"{origin}: expands to more than {MAX_DOCUMENT_NODES:,} values "
                                 "(aliases counted at every use; MAX_DOCUMENT_NODES)")  # fmt: skip
            if depth > MAX_DOCUMENT_DEPTH:
                raise UsageError(f"{origin}: nested deeper than {MAX_DOCUMENT_DEPTH} levels "
                                 "(MAX_DOCUMENT_DEPTH)")  # fmt: skip
            sizes[key] = (size, depth)
            continue
        if key in sizes:
            continue
        if key in open_nodes:
            raise UsageError(f"{origin}: an alias refers to a list or mapping that holds it")
        open_nodes.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    return []


def load_yaml(text: str, origin: str, loader: type[yaml.SafeLoader]) -> Any:
    """YAML `text` read with `loader` (a SafeLoader), its size checked first (`check_document`).

    Raises:
        UsageError: The document is too large or too deep; `yaml.YAMLError`: it is not YAML.
    """
    reader = loader(text)
    try:
        try:
            root = reader.get_single_node()
        except RecursionError:
            raise UsageError(f"{origin}: nested too deeply to read") from None
        if root is None:
            return None
        check_document(root, origin)
        return reader.construct_document(root)
    finally:
        reader.dispose()


def load_json(text: str, origin: str, **kwargs: Any) -> Any:
    """JSON `text` (`json.loads` with `kwargs`), nesting bounded by `MAX_DOCUMENT_DEPTH`.

    Raises:
        UsageError: Nested too deeply; `json.JSONDecodeError`: not JSON.
    """
    depth = deepest = 0
    quoted = escaped = False
    for char in text:  # brackets outside strings; cheaper than a parse that recurses
        if quoted:
            escaped, quoted = (False, True) if escaped else (char == "\\", char != '"')
        elif char == '"':
            quoted = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    if deepest > MAX_DOCUMENT_DEPTH:
        raise UsageError(f"{origin}: nested deeper than {MAX_DOCUMENT_DEPTH} levels "
                         "(MAX_DOCUMENT_DEPTH)")  # fmt: skip
    return json.loads(text, **kwargs)


def _parse(text: str, origin: str, as_json: bool) -> Any:
    if as_json:
        try:
            return load_json(text, origin, object_pairs_hook=_unique_pairs)
        except UsageError:
            raise
        except json.JSONDecodeError as error:
            raise ScenarioFileError(f"{origin}: not valid JSON at line {error.lineno}, column "
                                    f"{error.colno}: {error.msg}") from None  # fmt: skip
        except ValueError as error:
            raise ScenarioFileError(f"{origin}: not valid JSON: {error}") from None
    try:
        return load_yaml(text, origin, _Loader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = error.problem or error.context or "cannot parse"
        raise ScenarioFileError(f"{origin}: not valid YAML{where}: {problem}") from None
    except yaml.YAMLError as error:
        raise ScenarioFileError(f"{origin}: not valid YAML: {' '.join(str(error).split())}"
                                ) from None  # fmt: skip


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    for key in keys:
        if keys.count(key) > 1:
            raise ValueError(f"duplicate key {key!r}")
    return dict(pairs)


# YAML 1.2 reads 1e-3 as a number; PyYAML's YAML 1.1 resolver reads it as text.
_FLOAT = re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$""")


class _Loader(yaml.SafeLoader):
    """A SafeLoader that reads YAML 1.2 exponent floats and refuses duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, typing.Hashable) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            if isinstance(key, typing.Hashable):
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


class _Dumper(yaml.SafeDumper):
    """A SafeDumper that quotes text `_Loader` would read as a number."""


for _cls in (_Loader, _Dumper):
    _cls.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789"))


# --------------------------------------------------------------------------- the schema


def _build(data: Any, default_name: str | None) -> Scenario:
    if data is None:
        raise ScenarioFileError("empty; expected a mapping of scenario keys such as goal")
    top = _mapping(data, "", KEYS)
    if "goal" not in top and top.get("layout") is None:
        raise ScenarioFileError("goal: missing; give [x, y] or [x, y, heading] [m, m, rad] "
                                "(or a random `layout`)")  # fmt: skip
    hints = typing.get_type_hints(Scenario)
    values: dict[str, Any] = {} if default_name is None else {"name": default_name}
    values.update({k: _coerce(top[k], hints[k], k) for k in _PLAIN if k in top})
    for key in ("start", "goal"):
        if key in top:
            values[key] = _pose(top[key], key)
    values["obstacles"] = _obstacles(top.get("obstacles", []))
    values.update(_robots(top.get("robots", {})))
    values["planner"] = _planner(top.get("planner", {}))
    failures = _failures(top.get("failure"))
    for where, failure in failures:
        if failure.robot >= values["n_robots"]:
            raise ScenarioFileError(f"{where}.robot={failure.robot}: must be < robots.count="
                                    f"{values['n_robots']}")  # fmt: skip
    values["events"] = (*_disturbances(top.get("disturbance"), values["planner"]),
                        *(failure for _, failure in failures))  # fmt: skip
    if top.get("layout") is not None:
        values["layout"] = RandomLayout(**_section(top["layout"], "layout", RandomLayout))
    if "reward" in top:
        values["reward"] = RewardWeights(**_section(top["reward"], "reward", RewardWeights))
    if "noise" in top:
        values["noise"] = _noise(top["noise"])
    return Scenario(**values)


def _noise(value: Any) -> Noise:
    """The `noise` section: a preset name or `Noise` fields."""
    if isinstance(value, str):
        if value not in NOISE_PRESETS:
            hint = did_you_mean(value, sorted(NOISE_PRESETS), list_known=True)
            raise ScenarioFileError(f"noise={value!r}: unknown noise preset{hint}")
        return NOISE_PRESETS[value]
    return Noise(**_section(value, "noise", Noise))


def _pose(value: Any, where: str) -> tuple[float, float, float]:
    if not _is_list(value) or len(value) not in (2, 3):
        raise _expected(where, "[x, y] or [x, y, heading] [m, m, rad]", value)
    x, y, *heading = (_number(v, f"{where}[{i}]") for i, v in enumerate(value))
    return (x, y, heading[0] if heading else 0.0)


def _obstacles(value: Any) -> tuple[tuple[float, float, float], ...]:
    if not _is_list(value):
        raise _expected("obstacles", "a list of [x, y] or [x, y, radius] [m]", value)
    rows = []
    for i, row in enumerate(value):
        where = f"obstacles[{i}]"
        if not _is_list(row) or len(row) not in (2, 3):
            raise _expected(where, "[x, y] or [x, y, radius] [m]", row)
        numbers_ = [_number(v, f"{where}[{j}]") for j, v in enumerate(row)]
        rows.append((*numbers_[:2], numbers_[2] if len(numbers_) == 3 else POINT_OBSTACLE_RADIUS))
    return tuple(rows)


def _robots(value: Any) -> dict[str, Any]:
    robots = _mapping(value, "robots", _ROBOT_KEYS)
    out: dict[str, Any] = {}
    formation = robots.get("formation", _default("formation"))
    if isinstance(formation, str):
        out["formation"] = formation
    elif _is_list(formation):
        pairs = []
        for i, pair in enumerate(formation):
            if not _is_list(pair) or len(pair) != 2:
                raise _expected(f"robots.formation[{i}]", "[R_i, psi_i] [m, rad]", pair)
            pairs.append(tuple(_number(v, f"robots.formation[{i}][{j}]")
                               for j, v in enumerate(pair)))  # fmt: skip
        out["formation"] = tuple(pairs)
    else:
        raise _expected("robots.formation", "a formation name or a list of [R_i, psi_i]",
                        formation)  # fmt: skip
    default_count = len(out["formation"]) if _is_list(formation) else _default("n_robots")
    out["n_robots"] = _integer(robots.get("count", default_count), "robots.count")
    model = {k: v for k, v in robots.items() if k not in ("count", "formation")}
    hints = typing.get_type_hints(RobotSpec)
    out["robot"] = RobotSpec(**{k: _coerce(v, hints[k], f"robots.{k}") for k, v in model.items()})
    return out


def _planner(value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _expected("planner", "a mapping of planner parameters", value)
    for key in value:
        if not isinstance(key, str):
            raise _expected("planner", "parameter names as keys", key)
    return {k: _tuples(v) for k, v in value.items()}


def _disturbances(value: Any, planner: Mapping[str, Any]) -> list[Disturbance]:
    events: list[Disturbance] = []
    for where, item in _items(value, "disturbance", _DISTURBANCE_KEYS):
        step = _integer(item["step"], f"{where}.step") if "step" in item else None
        time = _number(item["time"], f"{where}.time") if "time" in item else None
        if step is None and time is None:
            raise ScenarioFileError(
                f"{where}: give `step` (pure simulation: after the motion "
                "of that plan step) and/or `time` [s] (physics)"
            )
        if time is None:
            Ts = planner.get("Ts")
            if not _is_number(Ts) or not Ts > 0:
                raise ScenarioFileError(
                    f"{where}.time: missing; the physics world needs the "
                    "time [s], or planner.Ts to place it at (step + 1) Ts"
                )
            time = plan_step_time(step, float(Ts))
        shift = {"time": time, "dx": _number(item.get("dx", 0.0), f"{where}.dx"),
                 "dy": _number(item.get("dy", 0.0), f"{where}.dy")}  # fmt: skip
        if "impulse" in item:
            shift["impulse"] = _coerce(item["impulse"], tuple[float, float], f"{where}.impulse")
        try:
            events.append(Disturbance(**shift) if step is None
                          else StepDisturbance(step=step, **shift))  # fmt: skip
        except ValueError as error:
            raise ScenarioFileError(str(error).replace("disturbance", where, 1)) from None
    return events


def _failures(value: Any) -> list[tuple[str, RobotFailure]]:
    hints = typing.get_type_hints(RobotFailure)
    events = []
    for where, item in _items(value, "failure", _FAILURE_KEYS):
        for key in ("time", "robot"):
            if key not in item:
                raise ScenarioFileError(f"{where}.{key}: missing")
        try:
            events.append((where, RobotFailure(**{k: _coerce(v, hints[k], f"{where}.{k}")
                                                  for k, v in item.items()})))  # fmt: skip
        except ValueError as error:
            raise ScenarioFileError(str(error).replace("failure", where, 1)) from None
    return events


def _section(value: Any, where: str, cls: type) -> dict[str, Any]:
    names = [f.name for f in dataclasses.fields(cls)]
    hints = typing.get_type_hints(cls)
    section = _mapping(value, where, names)
    return {k: _coerce(v, hints[k], f"{where}.{k}") for k, v in section.items()}


def _items(value: Any, where: str, keys: tuple[str, ...]) -> list[tuple[str, dict[str, Any]]]:
    """A mapping or a list of mappings, each with its name in error messages."""
    if value is None:
        return []
    if isinstance(value, Mapping):
        return [(where, _mapping(value, where, keys))]
    if not _is_list(value):
        raise _expected(where, "a mapping or a list of mappings", value)
    return [(f"{where}[{i}]", _mapping(v, f"{where}[{i}]", keys)) for i, v in enumerate(value)]


def _mapping(value: Any, where: str, known: tuple[str, ...] | list[str]) -> dict[str, Any]:
    """`value` as a dict, refusing keys not in `known` with the closest one suggested."""
    if not isinstance(value, Mapping):
        if not where:
            raise _expected("the top level", "a mapping of scenario keys", value)
        raise _expected(where, "a mapping of keys", value)
    for key in value:
        if key not in known:
            hint = did_you_mean(key, known)
            raise ScenarioFileError(f"{where + '.' if where else ''}{key}: unknown key{hint}")
    return dict(value)


# --------------------------------------------------------------------------- value types


def _coerce(value: Any, hint: Any, where: str) -> Any:
    """`value` checked against the type annotation `hint` of a config field."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, where)
    if origin is Literal:
        if value not in args:
            raise _expected(where, "one of " + ", ".join(map(repr, args)), value)
        return value
    if origin is tuple:
        if not _is_list(value) or len(value) != len(args):
            raise _expected(where, f"a list of {len(args)} values", value)
        return tuple(_coerce(v, a, f"{where}[{i}]")
                     for i, (v, a) in enumerate(zip(value, args, strict=True)))  # fmt: skip
    if hint is float:
        return _number(value, where)
    if hint is int:
        return _integer(value, where)
    if hint is str:
        if not isinstance(value, str):
            raise _expected(where, "text", value)
        return value
    raise TypeError(f"{where}: no file form for the type {hint!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _number(value: Any, where: str) -> float:
    if not _is_number(value):
        raise _expected(where, "a number", value)
    return float(value)


def _integer(value: Any, where: str) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise _expected(where, "an integer", value)
    return int(value)


def _is_list(value: Any) -> bool:
    return isinstance(value, list | tuple)


def _expected(where: str, kind: str, value: Any) -> ScenarioFileError:
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return ScenarioFileError(f"{where}: expected {kind}, got {text}")


def _tuples(value: Any) -> Any:
    """Lists as tuples, recursively (a planner's σ triples are tuples)."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _default(name: str) -> Any:
    field = next(f for f in dataclasses.fields(Scenario) if f.name == name)
    return field.default


_RENAMES = (
    (re.compile(r"\bscenario\.n_robots\b|\bn_robots(?==)"), "robots.count"),
    (re.compile(r"\bscenario\.formation\b"), "robots.formation"),
    (re.compile(r"\bscenario\."), ""),
    (re.compile(r"\brobot\."), "robots."),
)


def _file_names(message: str) -> str:
    """A config validation message with the fields named as the file names them."""
    for pattern, name in _RENAMES:
        message = pattern.sub(name, message)
    return message


# --------------------------------------------------------------------------- writing


def scenario_to_dict(scenario: Scenario, *, every_field: bool = False) -> dict[str, Any]:
    """The scenario as a scenario file's plain data (lists, dicts, numbers, text).

    The keys a hand-written file always has (name, start, goal, obstacles, robots, planner,
    as in `examples/my-slalom.yaml`) are always written; every other field only where it
    differs from its default, or with `every_field` every one (`layout` as None if unset).
    `scenario_from_dict` of the result equals `scenario` (events are written disturbances
    first, then failures).
    """
    if every_field:
        data = scenario_to_dict(scenario)
        data["robots"] = {**data["robots"], **_changed(scenario.robot, None)}
        rest = {k: _plain(getattr(scenario, k)) for k in _PLAIN if k != "name"}
        rest["layout"] = None if scenario.layout is None else _changed(scenario.layout, None)
        rest["reward"] = _changed(scenario.reward, None)
        rest["noise"] = _changed(scenario.noise, None)
        return {k: data.get(k, rest.get(k)) for k in KEYS if k in data or k in rest}
    data: dict[str, Any] = {
        "name": scenario.name,
        "start": list(scenario.start),
        "goal": list(scenario.goal),
        "obstacles": [list(o) for o in scenario.obstacles],
        "robots": {
            "count": scenario.n_robots,
            "formation": _plain(scenario.formation),
            **_changed(scenario.robot, RobotSpec()),
        },
        "planner": _plain(scenario.planner),
    }
    disturbances = [_disturbance_dict(e) for e in scenario.events if isinstance(e, Disturbance)]
    failures = [_changed(e, None) for e in scenario.events if isinstance(e, RobotFailure)]
    if len(disturbances) + len(failures) != len(scenario.events):
        raise TypeError(f"scenario.events: only Disturbance and RobotFailure can be written, "
                        f"got {scenario.events!r}")  # fmt: skip
    for key, items in (("disturbance", disturbances), ("failure", failures)):
        if items:
            data[key] = items[0] if len(items) == 1 else items
    defaults = {f.name: getattr(Scenario(), f.name) for f in dataclasses.fields(Scenario)}
    data.update({k: _plain(getattr(scenario, k)) for k in _PLAIN
                 if k != "name" and getattr(scenario, k) != defaults[k]})  # fmt: skip
    if scenario.layout is not None:
        data["layout"] = _changed(scenario.layout, RandomLayout())
    if scenario.reward != defaults["reward"]:
        data["reward"] = _changed(scenario.reward, RewardWeights())
    if scenario.noise != defaults["noise"]:
        data["noise"] = _changed(scenario.noise, Noise())
    return data


def dump_scenario(scenario: Scenario, *, template: bool = False) -> str:
    """The scenario as a commented YAML scenario file; `load_scenario` of it is equal to it.

    Each line carries the field's meaning and unit (`field_docs`, from the config docstrings);
    see `scenario_to_dict` for which fields are written. A `template` writes every field, and
    the sections the scenario leaves out (`layout`, `disturbance`, `failure`) as comments
    that list their fields with their defaults.
    """
    lines = ["# An mrcap-gym scenario file (SI units: m, kg, s, rad)."]
    for key, value in scenario_to_dict(scenario, every_field=template).items():
        note = comment(key)
        if key in ("robots", "layout", "reward", "noise") and value:
            lines.append(f"{key}:{note}")
            lines.extend(f"  {k}: {_flow(v)}{comment(f'{key}.{k}')}" for k, v in value.items())
        elif key in ("obstacles", "disturbance", "failure") and isinstance(value, list) \
                and len(value) > 1:  # fmt: skip
            lines.append(f"{key}:{note}")
            lines.extend(f"  - {_flow(v)}" for v in value)
        elif template and key == "layout" and value is None:
            lines += _commented_section(key, _changed(RandomLayout(), None))
        else:
            lines.append(f"{key}: {_flow(value)}{note}")
    if template:
        written = scenario_to_dict(scenario)
        absent = {  # None: a required field, with no default to show
            "disturbance": {"step": None, **_changed(Disturbance(time=0.0), None), "time": None},
            "failure": {**_changed(RobotFailure(time=0.0, robot=0), None), "time": None,
                        "robot": None},
        }  # fmt: skip
        for key, fields in absent.items():
            if key not in written:
                lines += _commented_section(key, fields)
    return "\n".join(lines) + "\n"


def _commented_section(key: str, fields: dict[str, Any]) -> list[str]:
    """A section the scenario leaves out, as comments: each field with its default (a field
    without one is left blank)."""
    lines = [f"# {key}:{comment(key)}"]
    for name, default in fields.items():
        value = "" if default is None else f" {_flow(default)}"
        lines.append(f"#   {name}:{value}{comment(f'{key}.{name}')}")
    return lines


def _disturbance_dict(event: Disturbance) -> dict[str, Any]:
    data: dict[str, Any] = {"step": event.step} if isinstance(event, StepDisturbance) else {}
    data.update(time=event.time, dx=event.dx, dy=event.dy)
    if any(event.impulse):
        data["impulse"] = list(event.impulse)
    return data


def _changed(value: Any, default: Any) -> dict[str, Any]:
    """A config dataclass's fields (those differing from `default`'s, if one is given)."""
    return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
            if default is None or getattr(value, f.name) != getattr(default, f.name)}  # fmt: skip


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if _is_list(value):
        return [_plain(v) for v in value]
    return value


def _flow(value: Any) -> str:
    text = yaml.dump(value, Dumper=_Dumper, default_flow_style=True, sort_keys=False, width=2**16)
    return text.removesuffix("\n...\n").strip()


__all__ = [
    "KEYS",
    "POINT_OBSTACLE_RADIUS",
    "SUFFIXES",
    "ScenarioFileError",
    "StepDisturbance",
    "dump_scenario",
    "load_scenario",
    "plan_step_at",
    "plan_step_time",
    "scenario_from_dict",
    "scenario_to_dict",
]
