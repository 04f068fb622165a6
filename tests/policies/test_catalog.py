"""`--policy` names: every planner and provider is reachable, and no module imports in a cycle."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from mrcap_env import make_scenario
from policies.baselines import ZeroPolicy
from policies.catalog import PROVIDERS, make_policy, names, register
from policies.planning.factory import PLANNERS

ROOT = Path(__file__).parents[2]
MODULES = ["policies.catalog", "policies.policy", "policies.baselines",
           "policies.learned.loaders", "policies.expert", "policies.planning.factory",
           "policies.planning.protocol", "policies.kinematic.run"]  # fmt: skip


@pytest.mark.parametrize("module", MODULES)
def test_each_module_imports_alone(module) -> None:
    """In a fresh interpreter; a provider never loads the catalog (no import cycle)."""
    loaded = "True" if module == "policies.catalog" else "'policies.catalog' not in sys.modules"
    probe = f"import sys, {module}; assert {loaded}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr


def test_every_planner_and_provider_name_is_a_policy() -> None:
    known = set(names())
    assert set(PLANNERS) <= known and {"random", "zero", "bc", "ppo"} <= known
    assert PROVIDERS == ("policies.baselines", "policies.learned.loaders")


@pytest.mark.parametrize("spec", ["mpc-c", "mpc-p:gf"])
def test_a_planner_policy_is_the_expert_driving_that_planner(spec) -> None:
    policy = make_policy(spec, make_scenario("open", planner={"N": 5}))
    assert policy.planner.params.label == {"mpc-c": "MPC-C G", "mpc-p:gf": "MPC-P GF"}[spec]
    assert policy.planner.params.N == 5


def test_an_unknown_policy_lists_the_names() -> None:
    with pytest.raises(ValueError, match="unknown policy 'nope'; known: "):
        make_policy("nope", make_scenario("open"))


def test_code_outside_the_package_can_register_a_name(monkeypatch) -> None:
    from policies import catalog

    monkeypatch.setattr(catalog, "_ADDED", {})
    register("still")(lambda scenario, action_mode, mode, arg, **_: ZeroPolicy(2 + len(arg)))
    assert "still" in names() and "fg" in names()
    assert make_policy("still:abc", make_scenario("open"))(None).shape == (5,)
