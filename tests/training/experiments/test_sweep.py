"""`mrcap sweep`: space files, a tiny sweep on a local Ray, resuming, and clear errors."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from mrcap_env.scenario.files import dump_scenario
from policies.catalog import make_policy
from training.cli.main import main
from training.cli.scenario import read_scenario
from training.experiments.simulate import run_kinematic
from training.experiments.sweep import run as sweep_module
from training.experiments.sweep.report import best_scenario, pareto_front
from training.experiments.sweep.run import RESULTS, run_sweep
from training.experiments.sweep.space import SpaceError
from training.experiments.sweep.space_file import load_space, parse_space
from training.experiments.sweep.trials import (
    METRIC_KEYS,
    paper_layout,
    prepare,
    run_trial,
    validate,
)

EXAMPLES = Path(__file__).parents[3] / "examples" / "sweeps"

TINY = {
    "name": "tiny",
    "method": "fg",
    "scenarios": ["paper-exp1"],
    "seeds": 1,
    "parameters": {
        "planner": {
            "N": 20,  # fixed: the paper's
            "sigma_obstacle": [0.03, 0.1],
            "tolerance": {
                "fields": ["relative_error_tol", "absolute_error_tol", "error_tol"],
                "values": [0.01, 0.1],
            },
            "sigma_state": {"times": [1, 1, 0.5], "values": [0.3, 1.0]},
        }
    },
    "accept": {"distance_to_goal_m": "< 0.06", "collision": "== false"},
    "objective": {"metric": "avg_deviation_m", "mode": "min"},
}
"""8 parameter sets of the factor graph on the paper's Exp 1."""


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray for the module (its start-up takes seconds)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    yield ray
    ray.shutdown()


def write_space(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


# --------------------------------------------------------------------------- the space


def test_grid_is_the_product_and_resolves_times_and_fields(tmp_path) -> None:
    space = parse_space(TINY, tmp_path / "tiny.yaml", METRIC_KEYS["kinematic"])
    sets = space.parameter_sets()
    assert len(sets) == 8 and len(space.trials()) == 8
    overrides = space.overrides(sets[-1])["planner"]
    assert overrides["N"] == 20 and overrides["sigma_state"] == (1.0, 1.0, 0.5)
    assert overrides["relative_error_tol"] == overrides["error_tol"] == 0.1
    assert space.columns == ("planner.sigma_obstacle", "planner.tolerance", "planner.sigma_state")


def test_random_sampling_is_seeded(tmp_path) -> None:
    data = {**TINY, "sampler": {"kind": "random", "samples": 5, "seed": 3},
            "parameters": {"planner": {"sigma_obstacle": {"log_uniform": [0.01, 1.0]},
                                       "max_iterations": {"int_uniform": [10, 20]}}}}  # fmt: skip
    first = parse_space(data).parameter_sets()
    assert first == parse_space(data).parameter_sets() and len(first) == 5
    assert all(0.01 <= s["planner.sigma_obstacle"] <= 1.0 for s in first)
    assert all(isinstance(s["planner.max_iterations"], int) for s in first)
    other = parse_space({**data, "sampler": {"kind": "random", "samples": 5, "seed": 4}})
    assert other.parameter_sets() != first


@pytest.mark.parametrize("name", ["table2-fg", "table2-mpc-c", "table2-mpc-p"])
def test_example_spaces_parse_and_build(name) -> None:
    space = load_space(EXAMPLES / f"{name}.yaml")
    trials = space.trials()
    assert 10 <= len(trials) <= 30  # scaled down: seconds, not hours
    setup = prepare(space, trials[0], paper_layout("paper-exp1"))
    assert (setup.mpc is None) == (space.method == "fg")


def test_pareto_front_keeps_the_non_dominated() -> None:
    points = np.array([[1.0, 5.0], [2.0, 2.0], [3.0, 3.0], [4.0, 1.0], [np.nan, 0.0], [2.0, 2.0]])
    assert pareto_front(points).tolist() == [0, 1, 3]


@pytest.mark.parametrize(
    "change, message",
    [
        ({"scenarios": None}, "scenarios: required"),
        ({"methd": "fg"}, "methd: unknown key; did you mean 'method'?"),
        ({"method": "mpc-x"}, "method: must be fg, mpc-c, mpc-p or hqp"),
        ({"parameters": {"planner": {"sigma_stat": [1.0]}}},
         "parameters.planner.sigma_stat: FactorGraphParams has no field 'sigma_stat'; "
         "did you mean 'sigma_state'?"),
        ({"parameters": {"planr": {"N": 5}}}, "parameters.planr: unknown key"),
        ({"parameters": {"planner": {"N": {"uniform": [5, 9]}}}},
         "uniform is for random sampling"),
        ({"parameters": {"planner": {"N": {"logspace": [0, 9, 3]}}}},
         "logspace needs positive end values"),
        ({"parameters": {"planner": {"N": []}}}, "an empty list of values"),
        ({"parameters": {"mpc": {"w_state": [1.0]}}}, "only for method mpc-c or mpc-p"),
        ({"method": "mpc-c", "parameters": {"mpc": {"N": [5]}}}, "set planner.N"),
        ({"accept": {"distance_to_goal_m": "about 0.06"}}, "must be a comparison"),
        ({"accept": {"distance_to_gaol_m": "< 0.06"}},
         "unknown metric 'distance_to_gaol_m'; did you mean 'distance_to_goal_m'?"),
        ({"objective": {"metric": "avg_deviation_m", "mode": "best"}}, "objective.mode"),
        ({"seeds": 0}, "seeds: a count must be >= 1"),
        ({"sampler": {"kind": "random"}}, "random sampling needs a count"),
    ],
)  # fmt: skip
def test_bad_space_gets_a_clear_error(tmp_path, change, message) -> None:
    data = {k: v for k, v in {**TINY, **change}.items() if v is not None}
    path = write_space(tmp_path / "bad.yaml", data)
    with pytest.raises(SpaceError) as info:
        load_space(path, METRIC_KEYS["kinematic"])
    assert message in str(info.value) and str(path) in str(info.value)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"parameters": {"planner": {"sigma_obstacle": [0.1, -1.0]}}},
         "sigma_obstacle must be positive"),
        ({"scenarios": ["nowhere.yaml"]}, "'nowhere.yaml' is neither a scenario"),
        ({"world": "physics", "accept": {"formation_rotations": "< 3"}},
         "not a metric of the physics world"),
    ],
)  # fmt: skip
def test_bad_values_fail_before_anything_runs(tmp_path, change, message) -> None:
    path = write_space(tmp_path / "bad.yaml", {**TINY, **change})
    with pytest.raises(SpaceError, match=message):
        run_sweep(path, tmp_path / "out", backend="local", quiet=True)
    assert not (tmp_path / "out" / RESULTS).exists()


def test_cli_reports_a_bad_space_in_one_line(tmp_path, capsys) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nparameters: [unclosed\n", encoding="utf-8")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "not valid yaml" in err.lower() and "Traceback" not in err and err.count("\n") == 1


# --------------------------------------------------------------------------- running


def test_kinematic_trial_is_what_mrcap_simulate_runs(tmp_path) -> None:
    space = parse_space(TINY, tmp_path / "tiny.yaml", METRIC_KEYS["kinematic"])
    trial = space.trials()[5]
    record = run_trial(space, trial)
    setup = prepare(space, trial, paper_layout("paper-exp1"))
    reference = run_kinematic(setup.scenario, "fg").record
    for key in ("distance_to_goal_m", "avg_deviation_m", "path_length_m", "collision",
                "min_obstacle_distance_m", "formation_rotations", "success"):  # fmt: skip
        assert record[key] == reference[key], key


SLALOM = """\
name: slalom
start: [-2.0, 0.0, 0.0]
goal: [7.0, 0.0, 0.0]
obstacles: [[1.0, 0.4], [2.0, -0.4, 0.1]]
planner: {N: 8, Ts: 8.0, sigma_obstacle: 0.05, mpc: {w_control: 0.01}}
disturbance: {step: 2, dx: 0.0, dy: 0.3}
"""
WALL_CLOCK = ("optimization_time_s", "solve_time_s")


def same(value: object, written: object) -> bool:
    """`value` as `mrcap simulate --json` writes it (NaN as null)."""
    if isinstance(value, float) and math.isnan(value):
        return written is None
    return value == written


@pytest.mark.parametrize("method", ["fg", "mpc-c:gf", "mpc-p"])
def test_a_kinematic_trial_records_what_mrcap_simulate_records_for_the_file(tmp_path, method):
    (tmp_path / "slalom.yaml").write_text(SLALOM)
    data = {"method": method, "scenarios": ["slalom.yaml"], "seeds": 1,
            "parameters": {"planner": {"N": 8}}}  # fmt: skip
    space = load_space(write_space(tmp_path / "space.yaml", data), METRIC_KEYS["kinematic"])
    (trial,) = space.trials()
    record = run_trial(space, trial)
    out = tmp_path / "simulated.json"
    argv = ["simulate", str(tmp_path / "slalom.yaml"), "--policy", method, "--json", str(out)]
    assert main(argv) == 0
    simulated = json.loads(out.read_text())
    assert set(record) == {*METRIC_KEYS["kinematic"], "statuses"} and set(record) <= set(simulated)
    for key in set(record) - set(WALL_CLOCK):
        assert same(record[key], simulated[key]), key


def test_the_best_file_of_an_mpc_sweep_runs_that_mpc_in_mrcap_simulate(tmp_path) -> None:
    data = {"method": "mpc-c:gf", "scenarios": ["paper-exp1"], "seeds": 1,
            "parameters": {"planner": {"N": 6}, "mpc": {"w_control": [0.5]}}}  # fmt: skip
    space = load_space(write_space(tmp_path / "space.yaml", data), METRIC_KEYS["kinematic"])
    (trial,) = space.trials()
    setup = prepare(space, trial, paper_layout("paper-exp1"))
    best = SimpleNamespace(config_id=trial.config_id, values=trial.values)
    path = tmp_path / "best.yaml"
    path.write_text(dump_scenario(best_scenario(space, best, trial.overrides, "paper-exp1")))
    scenario = read_scenario(str(path))  # its planner.mpc repeats form and algorithm
    assert run_kinematic(scenario, "mpc-c:gf").planner.params == setup.mpc
    assert make_policy("mpc-c:gf", scenario).planner.params.w_control == 0.5


@pytest.mark.slow
def test_tiny_sweep_on_ray_writes_results_and_the_best_scenario(tmp_path, ray_local) -> None:
    space = write_space(tmp_path / "tiny.yaml", TINY)
    result = run_sweep(space, tmp_path / "out", quiet=True)
    out = tmp_path / "out"
    rows = read_rows(out / RESULTS)
    assert len(rows) == 8 and len({r["trial_id"] for r in rows}) == 8
    assert all(int(r["worker"].rsplit(":", 1)[1]) != os.getpid() for r in rows)  # on Ray
    assert result.complete
    for name in ("configs.csv", "summary.json", "tradeoff.png", "best.yaml", "space.yaml"):
        assert (out / name).stat().st_size > 0, name
    best = result.best
    assert best is not None and best.accepted
    accepted = [c for c in result.configs if c.accepted]
    assert best.objective == min(c.objective for c in accepted)
    # The best file is a scenario file that `mrcap simulate` runs to the same numbers.
    scenario = read_scenario(str(out / "best.yaml"))
    assert scenario.planner["N"] == 20
    rerun = run_kinematic(scenario, "fg").record
    assert math.isclose(rerun["avg_deviation_m"], best.means["avg_deviation_m"], rel_tol=1e-12)


@pytest.mark.slow
def test_interrupted_sweep_resumes_without_redoing_finished_trials(
    tmp_path, ray_local, monkeypatch
) -> None:
    space = write_space(tmp_path / "tiny.yaml", TINY)
    out = tmp_path / "out"
    append = sweep_module.ResultsLog.append
    calls = {"n": 0}

    def interrupt_after_three(self, row):
        if calls["n"] == 3:
            raise KeyboardInterrupt
        calls["n"] += 1
        append(self, row)

    monkeypatch.setattr(sweep_module.ResultsLog, "append", interrupt_after_three)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(space, out, quiet=True)
    monkeypatch.setattr(sweep_module.ResultsLog, "append", append)
    before = read_rows(out / RESULTS)
    assert len(before) == 3
    with pytest.raises(ValueError, match="pass --resume"):
        run_sweep(space, out, quiet=True)
    with open(out / RESULTS, "a", encoding="utf-8") as f:
        f.write("cut,short")  # a crash in the middle of a line
    result = run_sweep(space, out, resume=True, quiet=True)
    after = read_rows(out / RESULTS)
    assert result.ran == 5 and result.complete and len(after) == 8
    assert after[:3] == before  # the finished trials are kept, not run again
    assert len({r["trial_id"] for r in after}) == 8
    assert run_sweep(space, out, resume=True, quiet=True).ran == 0


def test_resume_refuses_the_results_of_another_space(tmp_path) -> None:
    space = write_space(tmp_path / "tiny.yaml", {**TINY, "seeds": [0]})
    run_sweep(space, tmp_path / "out", backend="local", limit=1, quiet=True)
    other = {**TINY, "parameters": {"planner": {"N": 20, "sigma_obstacle": [0.1]}}}
    with pytest.raises(ValueError, match="different space"):
        run_sweep(write_space(tmp_path / "other.yaml", other), tmp_path / "out", resume=True,
                  backend="local", quiet=True)  # fmt: skip


@pytest.mark.slow
def test_physics_sweep_applies_reward_and_scenario_values(tmp_path, ray_local) -> None:
    data = {
        "name": "reward",
        "world": "physics",
        "scenarios": ["open"],
        "policy": {"mode": "continuous"},
        "parameters": {
            "scenario": {"time_limit": 15.0},
            "reward": {"progress": [1.0, 10.0], "effort": -0.01},
        },
        "objective": {"metric": "episode_return", "mode": "max"},
        "plot": {"x": "optimization_time_s", "y": "distance_to_goal_m"},
    }
    result = run_sweep(write_space(tmp_path / "reward.yaml", data), tmp_path / "out", quiet=True)
    assert len(result.rows) == 2
    for row in result.rows:
        weights = dataclasses.replace(
            read_scenario("open").reward, progress=row["reward.progress"], effort=-0.01
        )
        terms = ("progress", "collision", "joint_stress", "effort", "success")
        total = sum(getattr(weights, t) * row[f"return_{t}"] for t in terms)
        assert math.isclose(row["episode_return"], total, rel_tol=1e-9, abs_tol=1e-9)
        assert row["sim_time_s"] <= 15.0 + 1e-9
    assert result.best is not None and result.best.values["reward.progress"] == 10.0


def test_exponent_numbers_in_yaml_are_numbers(tmp_path) -> None:
    path = tmp_path / "exp.yaml"
    path.write_text(
        "scenarios: [paper-exp1]\nparameters:\n  planner:\n    sigma_obstacle: [1e-2, 3.0e-2]\n",
        encoding="utf-8",
    )
    assert load_space(path).domains[0].values == (0.01, 0.03)


@pytest.mark.parametrize("name, count", [("table2-fg", 6000), ("table2-mpc-c", 375),
                                         ("table2-mpc-p", 6000)])  # fmt: skip
def test_documented_full_grids_parse(tmp_path, name, count) -> None:
    lines: list[str] = []
    for line in (EXAMPLES / f"{name}.yaml").read_text(encoding="utf-8").splitlines():
        full = re.match(r"\s*# full: (\{.*\})", line)
        if full:  # the swept entry just above takes its full domain
            lines[-1] = f"{lines[-1].split(':')[0]}: {full.group(1)}"
        else:
            lines.append(line)
    path = tmp_path / f"{name}-full.yaml"
    path.write_text("\n".join(lines), encoding="utf-8")
    space = load_space(path)
    assert len(space.parameter_sets()) == count
    validate(space, space.trials()[:: max(1, count // 50)])
