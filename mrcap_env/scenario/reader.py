"""Scenario files read into a validated `Scenario`: the schema of `mrcap_env.scenario.files`.

`load_scenario` reads a path or text (`documents.parse_text`), `scenario_from_dict` builds the
scenario from the parsed data, section by section, every value checked (`coerce`), and
`scenario_from_mapping` also takes a `Scenario`'s own fields (what an env's `scenario=`
receives back from a JSON round trip).
"""

from __future__ import annotations

import dataclasses
import os
import re
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.inputs import MAX_SCENARIO_BYTES, read_input_text
from mrcap_env.scenario.coerce import (
    ScenarioFileError,
    coerce,
    expected,
    integer,
    is_list,
    is_number,
    items,
    mapping,
    number,
    tuples,
)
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
from mrcap_env.scenario.documents import parse_text
from mrcap_env.scenario.kinematic_disturbance import StepDisturbance, plan_step_time

POINT_OBSTACLE_RADIUS = 0.05
"""Radius of an obstacle written as `[x, y]` [m]: a thin pole, as in the `exp1` and `hw-*`
presets. The pure kinematic simulation uses only the centres."""

SUFFIXES = (".yaml", ".yml", ".json")
"""File name endings of scenario files (`.json` is read as JSON, the others as YAML)."""

_GROUPED = ("start", "goal", "obstacles", "n_robots", "formation", "robot", "events", "layout",
            "reward", "planner", "noise")  # fmt: skip
PLAIN_KEYS = tuple(f.name for f in dataclasses.fields(Scenario) if f.name not in _GROUPED)
"""Scenario fields that appear in a file under their own name with their own type."""
KEYS = ("name", "start", "goal", "obstacles", "robots", "planner", "disturbance", "failure",
        *(k for k in PLAIN_KEYS if k != "name"), "layout", "reward", "noise")  # fmt: skip
"""Top-level keys of a scenario file, in the order `dump_scenario` writes them."""
_ROBOT_KEYS = ("count", "formation", *(f.name for f in dataclasses.fields(RobotSpec)))
_DISTURBANCE_KEYS = ("step", "time", "dx", "dy", "impulse")
_FAILURE_KEYS = ("time", "robot", "mode")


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
        if len(text) > MAX_SCENARIO_BYTES:
            raise ScenarioFileError(f"scenario text: {len(text):,} characters, above the "
                                    f"{MAX_SCENARIO_BYTES:,} of a scenario file")  # fmt: skip
    else:
        path = Path(source)
        try:
            text = read_input_text(path, "scenario file", MAX_SCENARIO_BYTES)
        except UsageError as error:
            raise ScenarioFileError(str(error)) from None
        origin, stem, as_json = str(path), path.stem, path.suffix.lower() == ".json"
    data = parse_text(text, origin, as_json)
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
    values["planner"] = {k: tuples(v) for k, v in values["planner"].items()}
    if values["layout"] is not None:
        values["layout"] = RandomLayout(**{k: tuples(v) for k, v in values["layout"].items()})
    events: list[Disturbance | RobotFailure] = []
    for event in values["events"]:
        item = {k: tuples(v) for k, v in event.items()}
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


def _build(data: Any, default_name: str | None) -> Scenario:
    if data is None:
        raise ScenarioFileError("empty; expected a mapping of scenario keys such as goal")
    top = mapping(data, "", KEYS)
    if "goal" not in top and top.get("layout") is None:
        raise ScenarioFileError("goal: missing; give [x, y] or [x, y, heading] [m, m, rad] "
                                "(or a random `layout`)")  # fmt: skip
    hints = typing.get_type_hints(Scenario)
    values: dict[str, Any] = {} if default_name is None else {"name": default_name}
    values.update({k: coerce(top[k], hints[k], k) for k in PLAIN_KEYS if k in top})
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
    if not is_list(value) or len(value) not in (2, 3):
        raise expected(where, "[x, y] or [x, y, heading] [m, m, rad]", value)
    x, y, *heading = (number(v, f"{where}[{i}]") for i, v in enumerate(value))
    return (x, y, heading[0] if heading else 0.0)


def _obstacles(value: Any) -> tuple[tuple[float, float, float], ...]:
    if not is_list(value):
        raise expected("obstacles", "a list of [x, y] or [x, y, radius] [m]", value)
    rows = []
    for i, row in enumerate(value):
        where = f"obstacles[{i}]"
        if not is_list(row) or len(row) not in (2, 3):
            raise expected(where, "[x, y] or [x, y, radius] [m]", row)
        numbers_ = [number(v, f"{where}[{j}]") for j, v in enumerate(row)]
        rows.append((*numbers_[:2], numbers_[2] if len(numbers_) == 3 else POINT_OBSTACLE_RADIUS))
    return tuple(rows)


def _robots(value: Any) -> dict[str, Any]:
    robots = mapping(value, "robots", _ROBOT_KEYS)
    out: dict[str, Any] = {}
    formation = robots.get("formation", _default("formation"))
    if isinstance(formation, str):
        out["formation"] = formation
    elif is_list(formation):
        pairs = []
        for i, pair in enumerate(formation):
            if not is_list(pair) or len(pair) != 2:
                raise expected(f"robots.formation[{i}]", "[R_i, psi_i] [m, rad]", pair)
            pairs.append(tuple(number(v, f"robots.formation[{i}][{j}]")
                               for j, v in enumerate(pair)))  # fmt: skip
        out["formation"] = tuple(pairs)
    else:
        raise expected("robots.formation", "a formation name or a list of [R_i, psi_i]",
                        formation)  # fmt: skip
    default_count = len(out["formation"]) if is_list(formation) else _default("n_robots")
    out["n_robots"] = integer(robots.get("count", default_count), "robots.count")
    model = {k: v for k, v in robots.items() if k not in ("count", "formation")}
    hints = typing.get_type_hints(RobotSpec)
    out["robot"] = RobotSpec(**{k: coerce(v, hints[k], f"robots.{k}") for k, v in model.items()})
    return out


def _planner(value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise expected("planner", "a mapping of planner parameters", value)
    for key in value:
        if not isinstance(key, str):
            raise expected("planner", "parameter names as keys", key)
    return {k: tuples(v) for k, v in value.items()}


def _disturbances(value: Any, planner: Mapping[str, Any]) -> list[Disturbance]:
    events: list[Disturbance] = []
    for where, item in items(value, "disturbance", _DISTURBANCE_KEYS):
        step = integer(item["step"], f"{where}.step") if "step" in item else None
        time = number(item["time"], f"{where}.time") if "time" in item else None
        if step is None and time is None:
            raise ScenarioFileError(
                f"{where}: give `step` (pure simulation: after the motion "
                "of that plan step) and/or `time` [s] (physics)"
            )
        if time is None:
            Ts = planner.get("Ts")
            if not is_number(Ts) or not Ts > 0:
                raise ScenarioFileError(
                    f"{where}.time: missing; the physics world needs the "
                    "time [s], or planner.Ts to place it at (step + 1) Ts"
                )
            time = plan_step_time(step, float(Ts))
        shift = {"time": time, "dx": number(item.get("dx", 0.0), f"{where}.dx"),
                 "dy": number(item.get("dy", 0.0), f"{where}.dy")}  # fmt: skip
        if "impulse" in item:
            shift["impulse"] = coerce(item["impulse"], tuple[float, float], f"{where}.impulse")
        try:
            events.append(Disturbance(**shift) if step is None
                          else StepDisturbance(step=step, **shift))  # fmt: skip
        except ValueError as error:
            raise ScenarioFileError(str(error).replace("disturbance", where, 1)) from None
    return events


def _failures(value: Any) -> list[tuple[str, RobotFailure]]:
    hints = typing.get_type_hints(RobotFailure)
    events = []
    for where, item in items(value, "failure", _FAILURE_KEYS):
        for key in ("time", "robot"):
            if key not in item:
                raise ScenarioFileError(f"{where}.{key}: missing")
        try:
            events.append((where, RobotFailure(**{k: coerce(v, hints[k], f"{where}.{k}")
                                                  for k, v in item.items()})))  # fmt: skip
        except ValueError as error:
            raise ScenarioFileError(str(error).replace("failure", where, 1)) from None
    return events


def _section(value: Any, where: str, cls: type) -> dict[str, Any]:
    names = [f.name for f in dataclasses.fields(cls)]
    hints = typing.get_type_hints(cls)
    section = mapping(value, where, names)
    return {k: coerce(v, hints[k], f"{where}.{k}") for k, v in section.items()}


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


__all__ = [
    "KEYS",
    "POINT_OBSTACLE_RADIUS",
    "SUFFIXES",
    "load_scenario",
    "scenario_from_dict",
    "scenario_from_mapping",
]
