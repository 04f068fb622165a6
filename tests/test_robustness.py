"""Solver failures degrade safely; every command documents its options and fails cleanly."""

import numpy as np
import pytest

from mrcap_env import make_scenario
from mrcap_env.envs.transport import TransportEnv
from policies.expert import PlannerExpert, planner_params
from policies.planning.factor_graph import CentroidPlanner, straight_reference
from policies.planning.params import FactorGraphParams
from training.cli.main import build_parser, main
from training.experiments.rollout import run_episode

EXP1_OBSTACLES = np.array([[1, 0.4, 0], [2, -0.4, 0], [3, -0.6, 0], [4, 0.7, 0], [5, 0.4, 0]])


def _plan(params: FactorGraphParams, obstacles: np.ndarray):
    reference, u_ref = straight_reference(
        np.array([-2.0, 0.0]), np.array([7.0, 0.0]), params.N, params.Ts
    )
    return CentroidPlanner(params).plan(0, reference[0], reference, reference, u_ref, obstacles)


def test_lm_that_does_not_converge_is_reported_with_a_finite_plan() -> None:
    result = _plan(
        FactorGraphParams(
            max_iterations=1, relative_error_tol=1e-12, absolute_error_tol=1e-12, error_tol=1e-12
        ),
        EXP1_OBSTACLES,
    )
    assert result.status == "not_converged"
    assert np.all(np.isfinite(result.poses_xy)) and np.all(np.isfinite(result.controls_xy))


def test_goal_inside_an_obstacle_gives_a_finite_plan() -> None:
    result = _plan(FactorGraphParams(), np.array([[7.0, 0.0, 0.2]]))
    assert result.status in ("ok", "not_converged")
    assert np.all(np.isfinite(result.poses_xy))


def test_episode_goes_on_when_every_solve_fails(monkeypatch) -> None:
    def indeterminant(*args, **kwargs):
        raise RuntimeError("Indeterminant linear system detected while working near variable")

    monkeypatch.setattr("gtsam.LevenbergMarquardtOptimizer.optimize", indeterminant)
    scenario = make_scenario("open", time_limit=30.0)
    episode = run_episode(TransportEnv(scenario), PlannerExpert(scenario), seed=0)
    assert episode.metrics["solver_failures"] == episode.metrics["solver_plans"] > 0
    assert episode.metrics["truncated"] and np.all(np.isfinite(episode.trace.centroid_xy))


def test_unknown_planner_key_is_rejected() -> None:
    with pytest.raises(TypeError, match="not_a_parameter"):
        planner_params(make_scenario("open", planner={"not_a_parameter": 1.0}))


def _subcommands(parser) -> list[list[str]]:
    """Every (sub)command path of the parser."""
    out = []
    for action in parser._subparsers._group_actions if parser._subparsers else []:
        for name, sub in action.choices.items():
            out.append([name])
            out += [[name, *rest] for rest in _subcommands(sub)]
    return out


@pytest.mark.parametrize("path", _subcommands(build_parser()), ids=" ".join)
def test_every_command_has_help(path, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main([*path, "--help"])
    assert info.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_missing_file_is_one_line_error(tmp_path, capsys) -> None:
    assert main(["simulate", str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mrcap") and "\n" not in err
