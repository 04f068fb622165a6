"""The planner parameters the page shows and edits: name, kind, unit, help and current value.

Everything is read from the parameter dataclasses themselves (`FactorGraphParams`,
`MPCParams`: their fields, defaults, `Literal` choices and field docstrings), so a new
parameter appears in the page without touching the viewer.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import re
import typing
from typing import Any

from mrcap_env.scenario.config import Scenario
from policies.expert import planner_params
from policies.kinematic.run import kinematic_params
from policies.planning.mpc_params import MPCParams
from policies.planning.params import MPC_SECTION, FactorGraphParams

SLIDER_RANGES: dict[str, tuple[float, float]] = {
    "N": (2, 100), "Ts": (0.5, 20.0), "sigma_obstacle": (1e-3, 10.0),
    "system_radius": (0.05, 5.0), "safety_radius": (0.0, 3.0), "max_iterations": (1, 10_000),
    "relative_error_tol": (1e-6, 1.0), "absolute_error_tol": (1e-6, 1.0),
    "error_tol": (1e-6, 1.0), "lambda_initial": (1e-10, 1.0), "lambda_factor": (1.5, 100.0),
    "lambda_upper_bound": (1.0, 1e12),
    "mpc.horizon": (1, 50), "mpc.w_state": (1e-3, 1e3), "mpc.w_terminal": (0.1, 1e5),
    "mpc.w_control": (1e-6, 1.0), "mpc.w_motion": (1e-3, 1e3), "mpc.w_obstacle": (1e-3, 1e3),
    "mpc.max_evaluations": (10, 100_000), "mpc.relative_tol": (1e-8, 0.1),
    "mpc.absolute_tol": (1e-8, 0.1), "mpc.error_tol": (1e-8, 0.1),
}  # fmt: skip
"""The page's slider range (low, high) of each numeric parameter, in its unit; a slider only,
the typed field takes any value the planner accepts (the slider then rests at its end)."""
LOG_RATIO = 100.0
"""A range whose high / low reaches this (low > 0) gets a logarithmic slider."""

_GROUP = re.compile(r"\(([^()]*)\)")
_UNIT_PART = re.compile(r"^(m|s|rad|kg|N|N s|m/s|rad/s|m⁻²|m⁻² s²|dimensionless|steps)$")


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """First paragraph of each field's docstring of a dataclass, by field name."""
    try:
        tree = ast.parse(inspect.getsource(inspect.getmodule(cls)))
    except (OSError, TypeError):
        return {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == cls.__name__:
            return {
                a.target.id: " ".join(b.value.value.strip().split("\n\n")[0].split())
                for a, b in zip(node.body, node.body[1:], strict=False)
                if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
                and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)
            }  # fmt: skip
    return {}


def unit_of(doc: str) -> str:
    """The first parenthesised unit of a field docstring: ``"σ of ... (m, m, rad)."`` ->
    ``"m, m, rad"``; empty when it names none."""
    for group in _GROUP.findall(doc):
        if all(_UNIT_PART.match(part.strip()) for part in group.split(",")):
            return group
    return ""


def _kind(hint: Any, default: Any) -> tuple[str, list[str]]:
    choices = [str(c) for c in typing.get_args(hint)] if typing.get_origin(hint) is typing.Literal \
        else []  # fmt: skip
    if choices:
        return "choice", choices
    if isinstance(default, bool):
        return "bool", []
    if isinstance(default, int):
        return "int", []
    if isinstance(default, tuple):
        return "floats", []
    if isinstance(default, float):
        return "float", []
    return "text", []


def slider(key: str) -> dict[str, Any]:
    """The slider of parameter `key`: ``min``, ``max`` and ``log`` (None without a range)."""
    if key not in SLIDER_RANGES:
        return {"min": None, "max": None, "log": None}
    low, high = SLIDER_RANGES[key]
    return {"min": low, "max": high, "log": low > 0 and high / low >= LOG_RATIO}


def _rows(cls: type, values: Any, section: str) -> list[dict[str, Any]]:
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    rows = []
    for f in dataclasses.fields(cls):
        value = getattr(values, f.name)
        kind, choices = _kind(hints[f.name], value)
        doc = docs.get(f.name, "")
        key = f"{section}.{f.name}" if section else f.name
        rows.append({
            "key": key, **(slider(key) if kind in ("int", "float") else slider("")),
            "name": f.name, "section": section, "kind": kind, "choices": choices,
            "value": list(value) if isinstance(value, tuple) else value,
            "unit": unit_of(doc), "doc": doc,
        })  # fmt: skip
    return rows


def effective_params(scenario: Scenario, world: str) -> FactorGraphParams:
    """The factor graph's parameters a world runs `scenario` with (the scenario's overrides
    applied): `planner_params` on physics, `kinematic_params` on the kinematic world."""
    return planner_params(scenario) if world == "physics" else kinematic_params(scenario)


def mpc_params(scenario: Scenario, form: str = "C", algorithm: str = "G") -> MPCParams:
    """The MPC's parameters of `scenario` (its ``planner.mpc`` section over the paper's)."""
    own = {k: v for k, v in scenario.planner.get(MPC_SECTION, {}).items()
           if k not in ("form", "algorithm")}  # fmt: skip
    return MPCParams.paper(form, algorithm, **own)  # type: ignore[arg-type]


def schema(scenario: Scenario, world: str) -> list[dict[str, Any]]:
    """Every planner parameter as a row for the page: the factor graph's, then the MPC's
    (``mpc.NAME``; N, Ts and the radii follow the factor graph's and are left out)."""
    fg = effective_params(scenario, world)
    rows = _rows(FactorGraphParams, fg, "")
    shared = {"N", "Ts", "system_radius", "safety_radius", "form", "algorithm"}
    try:
        mpc = mpc_params(scenario)
    except (TypeError, ValueError):
        mpc = MPCParams.paper()
    rows += [r for r in _rows(MPCParams, mpc, MPC_SECTION) if r["name"] not in shared]
    return rows


def parameter_keys() -> list[str]:
    """Every key `schema` can return, for the did-you-mean of an unknown parameter."""
    fg = [f.name for f in dataclasses.fields(FactorGraphParams)]
    mpc = [f"{MPC_SECTION}.{f.name}" for f in dataclasses.fields(MPCParams)]
    return fg + mpc


__all__ = [
    "LOG_RATIO",
    "SLIDER_RANGES",
    "effective_params",
    "field_docs",
    "mpc_params",
    "parameter_keys",
    "schema",
    "slider",
    "unit_of",
]
