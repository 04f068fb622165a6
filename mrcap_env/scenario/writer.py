"""A `Scenario` written as a scenario file: plain data, or commented YAML that reads back equal.

`scenario_to_dict` gives the data (`every_field` for all of them), `dump_scenario` the YAML
with each field's meaning and unit as a comment (`field_docs`), or a template of every field.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import yaml

from mrcap_env.scenario.coerce import is_list
from mrcap_env.scenario.config import (
    Disturbance,
    Noise,
    RandomLayout,
    RewardWeights,
    RobotFailure,
    RobotSpec,
    Scenario,
)
from mrcap_env.scenario.documents import Dumper
from mrcap_env.scenario.field_docs import comment
from mrcap_env.scenario.kinematic_disturbance import StepDisturbance
from mrcap_env.scenario.reader import KEYS, PLAIN_KEYS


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
        rest = {k: _plain(getattr(scenario, k)) for k in PLAIN_KEYS if k != "name"}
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
    data.update({k: _plain(getattr(scenario, k)) for k in PLAIN_KEYS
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
    if is_list(value):
        return [_plain(v) for v in value]
    return value


def _flow(value: Any) -> str:
    text = yaml.dump(value, Dumper=Dumper, default_flow_style=True, sort_keys=False, width=2**16)
    return text.removesuffix("\n...\n").strip()


__all__ = ["dump_scenario", "scenario_to_dict"]
