"""What each key of a scenario file means, read from the config dataclasses' field docstrings.

One source for the comments `dump_scenario` writes and for the field reference of
docs/scenarios.md (`markdown_reference`, rendered by ``make docs``): a field documented in
`mrcap_env.scenario.config` is documented in both, with its unit and its default.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import json
import re
from collections.abc import Mapping
from typing import Any

from mrcap_env.scenario import config, formations
from mrcap_env.scenario.config import (
    NOISE_PRESETS,
    Disturbance,
    Noise,
    RandomLayout,
    RewardWeights,
    RobotFailure,
    RobotSpec,
    Scenario,
)
from mrcap_env.scenario.reader import KEYS, POINT_OBSTACLE_RADIUS

SECTIONS: dict[str, type] = {
    "robots": RobotSpec,
    "layout": RandomLayout,
    "reward": RewardWeights,
    "noise": Noise,
    "disturbance": Disturbance,
    "failure": RobotFailure,
}
"""Scenario-file sections and the config class whose fields they hold."""

COMMENTS = {
    "start": "x [m], y [m], heading [rad]",
    "goal": "x [m], y [m], heading [rad] (the heading is not required)",
    "obstacles": f"x [m], y [m], radius [m]; [x, y] gets {POINT_OBSTACLE_RADIUS} m",
    "robots.count": "number of robots I",
    "robots.formation": "(R_i [m], psi_i [rad]) per robot, or a name: "
    + ", ".join(formations.NAMES),
    "planner": "planner parameters (policies/planning/params.py), e.g. N, Ts [s]",
    "disturbance": "dx, dy [m]; step: after the motion of that plan step (pure simulation); "
    "time [s]: physics",
    "disturbance.step": "plan step k after whose motion the pure simulation shifts the team; "
    "without `time`, the physics world shifts it at (k + 1) Ts [s]",
    "failure": "time [s], robot index, mode: detach or unpowered",
    "layout": "start, goal and obstacles drawn at every reset",
    "reward": "reward weights",
    "noise": "sensor and actuator noise (all zero: none)",
}
"""Keys a scenario file names differently from the config field, or groups."""

_TOP_LEVEL = {
    "name": "Preset or user name; a file without one takes its stem.",
    "robots": "The team: `count`, `formation` and the robot model's fields",
    "noise": "Sensor and actuator noise (all zero: none): `Noise` fields, or a preset name ("
    + ", ".join(n for n in NOISE_PRESETS if n != "none")
    + ")",
}
"""The reference's own wording of a few top-level keys (the file's comments stay short)."""


@functools.cache
def field_docs() -> dict[str, dict[str, str]]:
    """Each config field's docstring (whitespace collapsed), by class and field; empty without
    the source (a frozen build)."""
    try:
        tree = ast.parse(inspect.getsource(config))
    except (OSError, TypeError):
        return {}
    docs: dict[str, dict[str, str]] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            docs[node.name] = {
                a.target.id: " ".join(b.value.value.split())
                for a, b in zip(node.body, node.body[1:], strict=False)
                if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
                and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)
            }  # fmt: skip
    return docs


def key_doc(key: str) -> str:
    """What the scenario-file key `key` (`time_limit`, `robots.mass`, `noise.delay`) means."""
    if key in COMMENTS:
        return COMMENTS[key]
    section, _, name = key.rpartition(".")
    owner = SECTIONS[section].__name__ if section else "Scenario"
    return field_docs().get(owner, {}).get(name, "")


def comment(key: str) -> str:
    """The YAML comment `dump_scenario` writes after `key` (none for an undocumented key)."""
    text = key_doc(key)
    return f"  # {text}" if text else ""


# --------------------------------------------------------------------------- the reference


def _value(value: Any) -> str:
    """A default as the file writes it (JSON flow: lists, numbers, text, null)."""
    if dataclasses.is_dataclass(value):
        return "–"
    if isinstance(value, Mapping):
        return "`{}`" if not value else f"`{json.dumps(dict(value))}`"
    if isinstance(value, tuple):
        value = json.loads(json.dumps(value))
    return f"`{json.dumps(value)}`"


def _units(doc: str) -> str:
    """The units a docstring states in brackets, in order (`[m]`, `[rad/s]`), or "–"."""
    units = list(dict.fromkeys(re.findall(r"\[([^\]\[,]+)\]", doc)))  # not [x, y]
    return ", ".join(units) if units else "–"


def _row(key: str, default: str, doc: str) -> str:
    cell = doc.replace("|", "\\|")
    return f"| `{key}` | {default} | {_units(doc)} | {cell} |"


def _defaults(cls: type) -> dict[str, str]:
    out = {"time": "from `step`, else required"} if cls is Disturbance else {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = _value(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = _value(f.default_factory())
        else:
            out.setdefault(f.name, "required")
    return out


HEADER = "| key | default | unit | meaning |\n|---|---|---|---|"


def markdown_reference(keys: tuple[str, ...] = KEYS) -> str:
    """Every key of a scenario file, top level in file order (`keys`), then each section.

    Each row gives the key, its default (as the file writes it), the units its docstring states
    and the docstring itself.
    """
    scenario = _defaults(Scenario)
    scenario.update(robots="–", reward="–", noise="–", disturbance="none", failure="none")
    lines = ["**Top level** (`Scenario`)", "", HEADER]
    for key in keys:
        doc = _TOP_LEVEL.get(key) or key_doc(key)
        if key in SECTIONS:
            doc = f"{doc.removesuffix('.')}; the `{key}` table below"
        lines.append(_row(key, scenario[key], doc))
    for section, cls in SECTIONS.items():
        lines += ["", f"**`{section}`** (`{cls.__name__}`)", "", HEADER]
        if section == "robots":
            lines.append(_row("robots.count", scenario["n_robots"], key_doc("robots.count")))
            lines.append(_row("robots.formation", scenario["formation"],
                              key_doc("robots.formation")))  # fmt: skip
        if section == "disturbance":
            lines.append(_row("disturbance.step", "–", key_doc("disturbance.step")))
        for name, default in _defaults(cls).items():
            lines.append(_row(f"{section}.{name}", default, key_doc(f"{section}.{name}")))
    return "\n".join(lines)
