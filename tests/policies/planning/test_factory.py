"""`make_planner`: every centroid planner from one table, behind one `Planner` protocol."""

from __future__ import annotations

import numpy as np
import pytest

from mrcap_env import make_scenario
from policies.planning.factor_graph import CentroidPlanner, straight_reference
from policies.planning.factory import (
    PLANNERS,
    canonical_method,
    make_planner,
    method_choices,
    parse_method,
    scenario_planner,
)
from policies.planning.mpc import MPCPlanner
from policies.planning.mpc_params import MPCParams
from policies.planning.params import FactorGraphParams
from policies.planning.protocol import PlanResult

SPECS = [name if not k.variants else f"{name}:{v}" for name, k in PLANNERS.items()
         for v in (k.variants or ("",))]  # fmt: skip


@pytest.mark.parametrize("spec", SPECS)
def test_every_planner_plans_one_step_with_the_factor_graphs_horizon(spec) -> None:
    params = FactorGraphParams(N=4)
    planner = make_planner(spec, params)
    assert (planner.params.N, planner.params.Ts) == (params.N, params.Ts)
    reference, u_ref = straight_reference((0.0, 0.0), (4.0, 0.0), params.N, params.Ts)
    result = planner.plan(0, reference[0], reference, reference, u_ref, [(2.0, 0.3)])
    assert isinstance(result, PlanResult) and result.status != "failed"
    assert result.poses_xy.shape == (5, 2) and np.isfinite(result.controls_xy).all()


def test_the_mpcs_take_table_ii_and_the_factor_graphs_task() -> None:
    params = FactorGraphParams(N=7, Ts=2.0, safety_radius=0.1)
    assert isinstance(make_planner("fg", params), CentroidPlanner)
    for spec, form, algorithm in [("mpc-c", "C", "G"), ("mpc-p:gf", "P", "GF"),
                                  ("mpc-c:GF", "C", "GF")]:  # fmt: skip
        planner = make_planner(spec, params, {"w_state": 2.0})
        assert isinstance(planner, MPCPlanner)
        expected = MPCParams.paper(form, algorithm, w_state=2.0).matching(params)  # type: ignore[arg-type]
        assert planner.params == expected


def test_a_written_out_mpc_section_must_agree_with_the_method() -> None:
    params = FactorGraphParams(N=4)
    written = {"form": "C", "algorithm": "GF", "w_control": 0.5}
    assert make_planner("mpc-c:gf", params, written).params.w_control == 0.5
    with pytest.raises(ValueError, match="planner.mpc.form='C': the method is MPC-P GF"):
        make_planner("mpc-p:gf", params, written)


@pytest.mark.parametrize("spec", ["nope", "fg:g", "mpc-c:x", "MPC-C", "mpc"])
def test_an_unknown_planner_names_the_choices(spec) -> None:
    with pytest.raises(ValueError, match="choose fg, mpc-c, mpc-p or hqp"):
        make_planner(spec, FactorGraphParams())


def test_method_names_are_normalised() -> None:
    assert parse_method("mpc-p") == ("mpc-p", "g") and parse_method("fg") == ("fg", None)
    assert canonical_method("mpc-c:GF") == "mpc-c:gf" and canonical_method("fg") == "fg"
    assert method_choices() == "fg, mpc-c, mpc-p or hqp (the MPCs optionally :g or :gf)"


def test_the_scenarios_mpc_section_reaches_the_mpc() -> None:
    scenario = make_scenario("open", planner={"N": 5, "mpc": {"w_terminal": 3.0}})
    params = FactorGraphParams(N=5)
    assert scenario_planner("mpc-c", scenario, params).params.w_terminal == 3.0
    assert isinstance(scenario_planner("fg", scenario, params), CentroidPlanner)
