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

This module is the public entry; the work is done by one module per job, whose public names
it re-exports:

| module | job |
|---|---|
| `reader` | the schema: `load_scenario`, `scenario_from_dict`, `scenario_from_mapping`, `KEYS` |
| `writer` | `scenario_to_dict`, `dump_scenario` (commented YAML, or a template of every field) |
| `documents` | YAML/JSON text to plain data, bounded (`load_yaml`, `load_json`, `MAX_DOCUMENT_*`) |
| `coerce` | each value checked against its field's type; `ScenarioFileError` |
| `field_docs` | each key's meaning and unit from the config docstrings (comments, docs) |
| `kinematic_disturbance` | `StepDisturbance`, `plan_step_time`, `plan_step_at` |
"""  # noqa: E501

from __future__ import annotations

from mrcap_env.scenario.coerce import ScenarioFileError
from mrcap_env.scenario.documents import (
    MAX_DOCUMENT_DEPTH,
    MAX_DOCUMENT_NODES,
    check_document,
    load_json,
    load_yaml,
)
from mrcap_env.scenario.kinematic_disturbance import StepDisturbance, plan_step_at, plan_step_time
from mrcap_env.scenario.reader import (
    KEYS,
    POINT_OBSTACLE_RADIUS,
    SUFFIXES,
    load_scenario,
    scenario_from_dict,
    scenario_from_mapping,
)
from mrcap_env.scenario.writer import dump_scenario, scenario_to_dict

__all__ = [
    "KEYS",
    "MAX_DOCUMENT_DEPTH",
    "MAX_DOCUMENT_NODES",
    "POINT_OBSTACLE_RADIUS",
    "SUFFIXES",
    "ScenarioFileError",
    "StepDisturbance",
    "check_document",
    "dump_scenario",
    "load_json",
    "load_scenario",
    "load_yaml",
    "plan_step_at",
    "plan_step_time",
    "scenario_from_dict",
    "scenario_from_mapping",
    "scenario_to_dict",
]
