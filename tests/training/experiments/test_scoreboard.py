"""`mrcap scoreboard`: the statistics, and a run with the expert and a BC agent."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from training.cli.main import main
from training.experiments.scoreboard import bootstrap, markdown, score


def _record(success: bool, seed: int, time: float = 10.0, path: float = 1.0) -> dict:
    return {
        "success": success,
        "seed": seed,
        "time_to_goal_s": time if success else None,
        "path_length_m": path,
        "avg_deviation_m": 0.1,
        "distance_to_goal_m": 0.01,
        "collisions": 0,
        "peak_joint_force_n": 1.0,
        "policy_ms_per_step": 0.1,
        "policy_max_ms_per_step": 0.3 + seed,
    }


def test_score_compares_each_policy_with_the_reference_on_the_same_seeds() -> None:
    ref = [_record(True, s) for s in range(10)]
    half = [_record(s % 2 == 0, s, time=20.0, path=1.5) for s in range(10)]
    rows = {r["policy"]: r for r in score({"fg": ref, "bc": half}, "fg", resamples=500)}
    assert rows["fg"]["success_rate"] == 1.0 and rows["fg"]["gap_to_reference"] == 0.0
    assert rows["fg"]["gap_ci95"] == [0.0, 0.0] and rows["fg"]["relative_time_to_goal"] == 1.0
    bc = rows["bc"]
    assert bc["success_rate"] == 0.5 and bc["gap_to_reference"] == -0.5
    assert bc["success_ci95"][0] < 0.5 < bc["success_ci95"][1]
    assert bc["both_succeeded"] == 5 and bc["failed_seeds"] == [1, 3, 5, 7, 9]
    assert bc["relative_time_to_goal"] == pytest.approx(2.0)
    assert bc["relative_path_length"] == pytest.approx(1.5)
    assert bc["relative_deviation"] == pytest.approx(1.0)
    assert bc["policy_ms_per_step"] == pytest.approx(0.1) and bc["policy_max_ms_per_step"] == 9.3
    table = markdown(list(rows.values()), "fg", "t")
    assert "| `bc` | 50% [" in table and table.count("\n") == 6


def test_no_deviation_ratio_against_a_reference_that_runs_straight() -> None:
    ref = [{**_record(True, s), "avg_deviation_m": 1e-4} for s in range(4)]
    other = [_record(True, s) for s in range(4)]
    rows = {r["policy"]: r for r in score({"fg": ref, "ppo": other}, "fg", resamples=50)}
    assert np.isnan(rows["ppo"]["relative_deviation"])
    assert rows["ppo"]["deviation_m"] == pytest.approx(0.1)
    assert "| – | 0.100 |" in markdown(list(rows.values()), "fg", "t")


def test_bootstrap_interval_is_seeded_and_brackets_the_mean() -> None:
    values = np.r_[np.ones(30), np.zeros(20)]
    a = bootstrap(values, np.random.default_rng(1), 1000)
    assert a == bootstrap(values, np.random.default_rng(1), 1000)
    assert a[0] < 0.6 < a[1] and 0.4 < a[0] and a[1] < 0.8


@pytest.mark.slow
def test_scoreboard_runs_every_policy_on_the_same_seeds(bc_run, tiny_set, tmp_path) -> None:
    out = tmp_path / "sb"
    assert (
        main(
            [
                "scoreboard",
                "--scenario",
                "open",
                *tiny_set,
                "--episodes",
                "3",
                "--seed",
                "0",
                "--policies",
                f"zero,random,bc:{bc_run}",
                "--gifs",
                "1",
                "--bootstrap",
                "200",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    data = json.loads((out / "scoreboard.json").read_text())
    names = [r["policy"] for r in data["rows"]]
    assert names == ["fg", "zero", "random", f"bc:{bc_run}"]  # the reference added first
    for spec, records in data["episodes"].items():
        assert [r["seed"] for r in records] == [0, 1, 2], spec
    assert data["rows"][0]["success_rate"] == 1.0 and data["rows"][1]["success_rate"] == 0.0
    zero = data["episodes"]["zero"]
    assert all(r["path_length_m"] < 1e-3 for r in zero)
    assert all(0 < r["policy_ms_per_step"] <= r["policy_max_ms_per_step"] for r in data["rows"])
    assert (out / "scoreboard.png").stat().st_size > 0
    assert "gap to fg" in (out / "scoreboard.md").read_text()
    failed = data["rows"][3]["failed_seeds"]
    gifs = data["gifs"].get(f"bc:{bc_run}", [])
    assert len(gifs) == min(1, len(failed)) and all(Path(p).stat().st_size > 0 for p in gifs)


def test_scoreboard_rejects_a_bad_spec_before_running(tmp_path, capsys) -> None:
    assert (
        main(
            [
                "scoreboard",
                "--scenario",
                "open",
                "--episodes",
                "1",
                "--policies",
                "bc:nowhere",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "nowhere" in capsys.readouterr().err
    assert not (tmp_path / "scoreboard.md").exists()


def test_policy_specs_import_light_and_never_training() -> None:
    """`policies.learned.loaders` registers its specs without torch, SB3 or `training`."""
    code = (
        "import sys, policies.baselines, policies.learned.loaders, policies.learned.view\n"
        "heavy = [m for m in sys.modules if m.split('.')[0] in "
        "('torch', 'stable_baselines3', 'training')]\n"
        "assert not heavy, heavy"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.slow
def test_ray_backend_gives_the_local_results(tiny_set, tmp_path) -> None:
    import json

    from training.cli.main import main

    tables = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        argv = [
            "scoreboard",
            "--scenario",
            "open",
            *tiny_set,
            "--episodes",
            "2",
            "--policies",
            "fg,zero",
            "--backend",
            backend,
            "--out",
            str(out),
            "--quiet",
        ]
        assert main(argv) == 0
        rows = json.loads((out / "scoreboard.json").read_text())["rows"]
        tables[backend] = [(r["policy"], r["success_rate"], r["distance_to_goal_m"]) for r in rows]
    assert tables["ray"] == tables["local"]


def test_batched_scoreboard_scores_what_the_single_env_scores(tiny_overrides, tmp_path) -> None:
    """Seeds run as the teams of a batched world: the same episodes, metric for metric."""
    from training.experiments.scoreboard import run_scoreboard

    common = {"policies": ["zero", "random"], "scenario": "open", "episodes": 3,
              "overrides": dict(tiny_overrides), "bootstrap": 50, "quiet": True}  # fmt: skip
    single = run_scoreboard(**common, out=tmp_path / "single")
    batched = run_scoreboard(**common, out=tmp_path / "batched", batch=2)
    for spec, records in single["episodes"].items():
        others = batched["episodes"][spec]
        assert [r["seed"] for r in others] == [0, 1, 2]
        for record, other in zip(records, others, strict=True):
            for key in ("success", "steps", "collisions", "truncated"):
                assert other[key] == record[key], (spec, key)
            for key in ("path_length_m", "distance_to_goal_m", "peak_joint_force_n"):
                assert other[key] == pytest.approx(record[key], rel=1e-4, abs=1e-6), (spec, key)
            assert 0 < other["policy_ms_per_step"] <= other["policy_max_ms_per_step"]
    assert single["rows"][0]["success_rate"] == batched["rows"][0]["success_rate"] == 1.0


def test_a_second_scoreboard_in_the_process_scores_its_own_scenario(tiny_overrides, tmp_path):
    """The per-process cache of envs is keyed by the scenario too, not by the spec alone."""
    from training.experiments.scoreboard import run_scoreboard

    common = {"policies": ["zero"], "episodes": 1, "bootstrap": 10, "quiet": True}
    run_scoreboard(**common, scenario="exp2", out=tmp_path / "a")
    tiny = run_scoreboard(**common, scenario="open", overrides=dict(tiny_overrides),
                          out=tmp_path / "b")  # fmt: skip
    assert tiny["episodes"]["fg"][0]["success"]  # the tiny goal, not exp2's
    assert tiny["episodes"]["fg"][0]["sim_time_s"] <= 20.0
