"""`--policy` names: a small registry from a spec string to a policy object.

A policy has `reset(seed=None)`, `__call__(obs) -> action` and a `last_info` dict.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario.config import Scenario


class Policy(Protocol):
    """What `mrcap evaluate` drives."""

    last_info: dict[str, Any]

    def reset(self, seed: int | None = None) -> None: ...

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


Factory = Callable[..., Policy]
_REGISTRY: dict[str, Factory] = {}


def register(name: str) -> Callable[[Factory], Factory]:
    """Decorator: make a factory available as `--policy NAME[:ARG]`."""

    def add(factory: Factory) -> Factory:
        _REGISTRY[name] = factory
        return factory

    return add


def _register_others() -> None:
    """Import the modules that register more policies (light: torch loads only on use)."""
    import policies.baselines  # noqa: F401  (random, zero)
    import policies.learned.loaders  # noqa: F401  (bc:, dagger:, ppo:, sac:, ppo-shared:)


def names() -> list[str]:
    """Registered policy names."""
    _register_others()
    return sorted(_REGISTRY)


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
    _register_others()
    if name not in _REGISTRY:
        raise UsageError(f"unknown policy {name!r}{did_you_mean(name, names(), list_known=True)}")
    return _REGISTRY[name](scenario, action_mode, mode, arg or None, **options)


@register("fg")
def _factor_graph(
    scenario: Scenario,
    action_mode: str,
    mode: str,
    arg: str | None,
    reference: str = "corridor",
    **_: Any,
) -> Policy:
    from policies.expert import FactorGraphExpert

    return FactorGraphExpert(scenario, mode=mode, action_mode=action_mode, reference=reference)


def _mpc(
    form: str, scenario: Scenario, action_mode: str, mode: str, arg: str | None, reference: str
) -> Policy:
    """The closed-loop expert driven by an MPC baseline; `arg` is ``g`` (default) or ``gf``."""
    from policies.expert import FactorGraphExpert, planner_params
    from policies.planning.mpc import MPCPlanner
    from policies.planning.mpc_params import MPCParams
    from policies.planning.params import MPC_SECTION

    params = planner_params(scenario)
    overrides = scenario.planner.get(MPC_SECTION, {})
    mpc = MPCParams.from_spec(f"{form}:{arg or 'g'}", **overrides).matching(params)
    return FactorGraphExpert(
        scenario,
        mode=mode,
        action_mode=action_mode,
        reference=reference,
        params=params,
        planner=MPCPlanner(mpc),
    )


@register("mpc-c")
def _mpc_c(
    scenario: Scenario,
    action_mode: str,
    mode: str,
    arg: str | None,
    reference: str = "corridor",
    **_: Any,
) -> Policy:
    """MPC-C (motion model and obstacles as constraints): `mpc-c` or `mpc-c:g` (AUGLAG),
    `mpc-c:gf` (COBYLA)."""
    return _mpc("C", scenario, action_mode, mode, arg, reference)


@register("mpc-p")
def _mpc_p(
    scenario: Scenario,
    action_mode: str,
    mode: str,
    arg: str | None,
    reference: str = "corridor",
    **_: Any,
) -> Policy:
    """MPC-P (both as penalties): `mpc-p`, `mpc-p:g` (AUGLAG) or `mpc-p:gf` (COBYLA)."""
    return _mpc("P", scenario, action_mode, mode, arg, reference)
