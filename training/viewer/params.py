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


def _rows(cls: type, values: Any, section: str) -> list[dict[str, Any]]:
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    rows = []
    for f in dataclasses.fields(cls):
        value = getattr(values, f.name)
        kind, choices = _kind(hints[f.name], value)
        doc = docs.get(f.name, "")
        rows.append({
            "key": f"{section}.{f.name}" if section else f.name,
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


__all__ = ["effective_params", "field_docs", "mpc_params", "parameter_keys", "schema", "unit_of"]
