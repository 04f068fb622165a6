"""Every centroid planner by name, from one table: `make_planner("mpc-c:gf", params)`.

| method | planner | variants |
|---|---|---|
| ``fg`` | `CentroidPlanner`: the MR.CAP factor graph, GTSAM's Levenberg-Marquardt | none |
| ``mpc-c`` | `MPCPlanner`, MPC-C (motion model and obstacles as constraints), Table II's column | ``:g`` AUGLAG (default), ``:gf`` COBYLA |
| ``mpc-p`` | `MPCPlanner`, MPC-P (both as penalties), Table II's column | ``:g`` AUGLAG (default), ``:gf`` COBYLA |
| ``hqp`` | `HQPPlanner`, hierarchical QP (formation and limits, local avoidance, goal) | none |

Every planner gets the factor graph's parameters: an MPC takes N, Ts and the radii from them
(`MPCParams.matching`), so all planners solve the same task. An MPC's own fields come from its
`options` (a scenario's ``planner.mpc`` section). `mrcap simulate`, `mrcap sweep`, `mrcap bench`
and the `--policy` names of `policies.catalog` all build their planner here, and the paper's
tables and figures name and colour it from here (`planner_label`, `planner_colour`): adding a
planner is one entry in :data:`PLANNERS`. A method is spelled ``name:variant`` (``mpc-c:g``,
`canonical_method`) wherever it is a key: in results, tables and `--methods`.
"""  # noqa: E501

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from mrcap_env.scenario.config import Scenario
from policies.planning.params import MPC_SECTION, FactorGraphParams
from policies.planning.protocol import Planner

Build = Callable[[FactorGraphParams, str | None, Mapping[str, Any]], Planner]
"""(factor-graph parameters, variant or None, the planner's own options) -> planner."""


@dataclass(frozen=True)
class PlannerKind:
    """One entry of :data:`PLANNERS`."""

    name: str
    """The method name (``--policy``, a sweep's ``method``)."""
    summary: str
    """One line for help texts."""
    build: Build
    variants: tuple[str, ...] = ()
    """Allowed ``:VARIANT`` suffixes, the default first; empty: none."""
    scenario_options: Callable[[Scenario], Mapping[str, Any]] | None = None
    """The planner's own options from a scenario; None: its ``planner.mpc`` section."""
    label: str = ""
    """Its name in tables and figures (``MPC-C``); a variant adds its own (``MPC-C GF``)."""
    colours: tuple[str, ...] = ()
    """Its colour in figures (hex), one per variant in the order of `variants`, else one."""

    def methods(self) -> tuple[str, ...]:
        """Its methods, each spelled as `canonical_method` spells it (``mpc-c:g``, ``fg``)."""
        return tuple(f"{self.name}:{v}" for v in self.variants) or (self.name,)


def _factor_graph(params: FactorGraphParams, variant: str | None, options: Mapping) -> Planner:
    from policies.planning.factor_graph import CentroidPlanner

    return CentroidPlanner(params)


def _mpc(form: str) -> Build:
    def build(params: FactorGraphParams, variant: str | None, options: Mapping) -> Planner:
        from policies.planning.mpc import MPCPlanner
        from policies.planning.mpc_params import MPCParams

        algorithm = (variant or "g").upper()
        own = dict(options)
        for name, value in (("form", form), ("algorithm", algorithm)):
            given = own.pop(name, value)  # a written-out MPCParams repeats them
            if given != value:
                raise ValueError(f"planner.mpc.{name}={given!r}: the method is MPC-{form} "
                                 f"{algorithm}")  # fmt: skip
        mpc = MPCParams.paper(form, algorithm, **own)  # type: ignore[arg-type]
        return MPCPlanner(mpc.matching(params))

    return build


def _hqp(params: FactorGraphParams, variant: str | None, options: Mapping) -> Planner:
    from policies.planning.hqp import HQPPlanner
    from policies.planning.hqp_params import HQPParams

    return HQPPlanner(HQPParams(**options).matching(params))


def _hqp_options(scenario: Scenario) -> Mapping[str, Any]:
    """HQP's wheel limit is the scenario robots' rim speed."""
    return {"max_speed": scenario.robot.max_speed}


PLANNERS: dict[str, PlannerKind] = {
    kind.name: kind
    for kind in (
        PlannerKind(
            name="fg",
            summary="the MR.CAP factor graph",
            build=_factor_graph,
            label="FG",
            colours=("#1b6fb5",),
        ),
        PlannerKind(
            name="mpc-c",
            summary="MPC-C (motion model and obstacles as constraints)",
            build=_mpc("C"),
            variants=("g", "gf"),
            label="MPC-C",
            colours=("#d1495b", "#f08a4b"),
        ),
        PlannerKind(
            name="mpc-p",
            summary="MPC-P (motion model and obstacles as penalties)",
            build=_mpc("P"),
            variants=("g", "gf"),
            label="MPC-P",
            colours=("#2a9d54", "#8bc34a"),
        ),
        PlannerKind(
            name="hqp",
            summary="HQP (prioritised QPs: formation and limits, local avoidance, goal)",
            build=_hqp,
            scenario_options=_hqp_options,
            label="HQP",
            colours=("#e0a100",),
        ),
    )
}
"""Every centroid planner, by method name."""


def method_choices() -> str:
    """The methods for an error message: ``fg, mpc-c or mpc-p (the MPCs optionally :g or :gf)``."""
    names = list(PLANNERS)
    text = ", ".join(names[:-1]) + f" or {names[-1]}" if len(names) > 1 else names[0]
    variants = sorted({v for kind in PLANNERS.values() for v in kind.variants})
    if variants:
        with_variants = [k.name for k in PLANNERS.values() if k.variants]
        who = "the MPCs" if all(n.startswith("mpc-") for n in with_variants) else "some"
        text += f" ({who} optionally {' or '.join(':' + v for v in variants)})"
    return text


def parse_method(method: str) -> tuple[str, str | None]:
    """``"mpc-c:GF"`` -> ``("mpc-c", "gf")``; ``"mpc-p"`` -> ``("mpc-p", "g")`` (the default).

    The name is exact, the variant in any case.

    Raises:
        ValueError: Not a method of :data:`PLANNERS`, or a variant it does not have.
    """
    name, _, variant = method.partition(":")
    variant = variant.lower()
    kind = PLANNERS.get(name)
    if kind is None or (variant and variant not in kind.variants):
        raise ValueError(f"unknown planner {method!r}: choose {method_choices()}")
    return name, (variant or kind.variants[0]) if kind.variants else None


def canonical_method(method: str) -> str:
    """The method with its variant written out: ``"mpc-c"`` -> ``"mpc-c:g"``, ``"fg"``."""
    name, variant = parse_method(method)
    return name if variant is None else f"{name}:{variant}"


def planner_label(method: str) -> str:
    """The method's name in tables: ``"mpc-c"`` -> ``"MPC-C G"``, ``"hqp"`` -> ``"HQP"``."""
    name, variant = parse_method(method)
    label = PLANNERS[name].label
    return label if variant is None else f"{label} {variant.upper()}"


def planner_colour(method: str) -> str:
    """The method's colour in figures (hex): one per planner and variant."""
    name, variant = parse_method(method)
    kind = PLANNERS[name]
    return kind.colours[kind.variants.index(variant) if variant else 0]


def make_planner(
    method: str, params: FactorGraphParams, options: Mapping[str, Any] | None = None
) -> Planner:
    """The planner of `method` (``fg``, ``mpc-c[:g|:gf]``, ``mpc-p[:g|:gf]``, ``hqp``).

    Args:
        method: A name of :data:`PLANNERS`, optionally with ``:VARIANT``.
        params: The factor graph's parameters (an MPC matches its N, Ts and radii to them).
        options: The planner's own parameters (an MPC: `MPCParams` fields, HQP: `HQPParams`
            fields); None for none.
    """
    name, variant = parse_method(method)
    return PLANNERS[name].build(params, variant, options or {})


def scenario_planner(method: str, scenario: Scenario, params: FactorGraphParams) -> Planner:
    """The planner of `method` with `params` and its options from the scenario (an MPC: the
    ``planner.mpc`` section)."""
    kind = PLANNERS[parse_method(method)[0]]
    if kind.scenario_options is not None:
        return make_planner(method, params, kind.scenario_options(scenario))
    return make_planner(method, params, scenario.planner.get(MPC_SECTION, {}))


__all__ = [
    "PLANNERS",
    "PlannerKind",
    "canonical_method",
    "make_planner",
    "method_choices",
    "parse_method",
    "planner_colour",
    "planner_label",
    "scenario_planner",
]
