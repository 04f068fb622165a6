"""`--policy` names: from a spec string ``NAME[:ARG]`` to a policy object (`policies.policy`).

The names come from one table per providing module, read on first use (torch loads only
when a learned policy is built):

| module | names |
|---|---|
| `policies.catalog` (here) | every centroid planner of `policies.planning.factory.PLANNERS` (``fg``, ``mpc-c``, ``mpc-p``), driven by the closed-loop expert |
| `policies.baselines` | ``random``, ``zero`` |
| `policies.learned.loaders` | ``bc:RUN``, ``dagger:RUN``, ``ppo:RUN``, ``sac:RUN``, ``ppo-shared:RUN``, ``ppo-vec:RUN``, ``mappo:RUN``, ``ippo:RUN`` |

A new kind of policy: a ``POLICIES`` table in its module and the module's name in
:data:`PROVIDERS`; a new planner: an entry in `PLANNERS`.
"""  # noqa: E501

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario.config import Scenario
from policies.planning.factory import PLANNERS, scenario_planner
from policies.policy import Factory, Policy

PROVIDERS: tuple[str, ...] = ("policies.baselines", "policies.learned.loaders")
"""Modules with a ``POLICIES`` table of more names."""


def _expert(method: str) -> Factory:
    """The closed-loop expert driving the planner `method` (``NAME:ARG`` picks its variant)."""

    def make(
        scenario: Scenario,
        action_mode: str,
        mode: str,
        arg: str | None,
        reference: str = "corridor",
        **_: Any,
    ) -> Policy:
        from policies.expert import PlannerExpert, planner_params  # loads GTSAM

        params = planner_params(scenario)
        planner = scenario_planner(f"{method}:{arg}" if arg else method, scenario, params)
        return PlannerExpert(scenario, mode=mode, action_mode=action_mode,
                                 reference=reference, params=params, planner=planner)  # fmt: skip

    kind = PLANNERS[method]
    variants = f" (`{method}:{'`, `'.join(kind.variants)}`)" if kind.variants else ""
    make.__doc__ = f"`{method}`{variants}: the expert with {kind.summary}."
    return make


_PLANNER_POLICIES: dict[str, Factory] = {name: _expert(name) for name in PLANNERS}
_PROVIDED: dict[str, Factory] = {}
_ADDED: dict[str, Factory] = {}


def register(name: str) -> Callable[[Factory], Factory]:
    """Decorator: add a factory as `--policy NAME[:ARG]` from code outside the package."""

    def add(factory: Factory) -> Factory:
        _ADDED[name] = factory
        return factory

    return add


def _registry() -> dict[str, Factory]:
    """Every name: the planners', each provider's ``POLICIES`` (read once), then `register`'s."""
    if not _PROVIDED:
        for module in PROVIDERS:
            _PROVIDED.update(importlib.import_module(module).POLICIES)
    return {**_PLANNER_POLICIES, **_PROVIDED, **_ADDED}


def names() -> list[str]:
    """Registered policy names."""
    return sorted(_registry())


def make_policy(
    spec: str,
    scenario: Scenario,
    *,
    action_mode: str = "wheels",
    mode: str = "paper",
    **options: Any,
) -> Policy:
    """Build the policy `spec` ("fg", or "name:ARG" such as a checkpoint path).

    A factory takes (scenario, action_mode, mode, arg) and the keyword `options` it knows
    (for example the expert's `reference`); it ignores the others.
    """
    name, _, arg = spec.partition(":")
    registry = _registry()
    if name not in registry:
        raise UsageError(f"unknown policy {name!r}{did_you_mean(name, names(), list_known=True)}")
    return registry[name](scenario, action_mode, mode, arg or None, **options)


__all__ = ["PROVIDERS", "Factory", "Policy", "make_policy", "names", "register"]
