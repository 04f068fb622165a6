"""Aggregates over training seeds: the IQM, its stratified-bootstrap interval, run groups."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import trim_mean

from training.experiments.aggregate import aggregate, expand_groups, iqm, iqm_interval


@pytest.mark.parametrize("n", [4, 8, 12, 40])
def test_iqm_is_the_25_percent_trimmed_mean(n: int) -> None:
    values = np.random.default_rng(n).normal(size=n)
    assert iqm(values) == pytest.approx(trim_mean(values, 0.25))


def test_iqm_ignores_one_outlier_of_three_and_keeps_a_single_value() -> None:
    assert iqm(np.array([0.9, 0.9, 0.0])) == pytest.approx((0.9 / 3 + 0.9 / 12) / 0.5)
    assert iqm(np.array([0.4])) == pytest.approx(0.4)
    np.testing.assert_allclose(iqm(np.ones((3, 5)), axis=1), np.ones(3))


def test_the_interval_holds_the_estimate_and_shrinks_with_more_layouts() -> None:
    rng = np.random.default_rng(0)
    few = (rng.random((3, 20)) < 0.7).astype(float)
    many = (rng.random((3, 400)) < 0.7).astype(float)
    e_few, lo_few, hi_few = iqm_interval(few, np.random.default_rng(1), 500)
    e_many, lo_many, hi_many = iqm_interval(many, np.random.default_rng(1), 500)
    assert lo_few <= e_few <= hi_few and lo_many <= e_many <= hi_many
    assert hi_many - lo_many < hi_few - lo_few
    assert iqm_interval(np.ones((1, 10)), np.random.default_rng(0), 50) == (1.0, 1.0, 1.0)


def test_the_interval_is_deterministic_given_its_generator() -> None:
    scores = (np.random.default_rng(3).random((4, 30)) < 0.5).astype(float)
    assert iqm_interval(scores, np.random.default_rng(7), 200) == iqm_interval(
        scores, np.random.default_rng(7), 200
    )


def test_a_bad_matrix_is_refused() -> None:
    with pytest.raises(ValueError, match="non-empty"):
        iqm_interval(np.ones(5), np.random.default_rng(0))


def test_a_glob_names_the_runs_of_a_group(tmp_path) -> None:
    for seed in (2, 0, 1):
        (tmp_path / f"bc-s{seed}").mkdir()
    (tmp_path / "bc-s9.txt").write_text("not a folder")
    groups = expand_groups(["fg", f"bc:{tmp_path}/bc-s*", f"bc:{tmp_path}/bc-s0"])
    assert groups["fg"] == ["fg"]
    assert groups[f"bc:{tmp_path}/bc-s*"] == [f"bc:{tmp_path}/bc-s{i}" for i in range(3)]
    assert groups[f"bc:{tmp_path}/bc-s0"] == [f"bc:{tmp_path}/bc-s0"]
    with pytest.raises(ValueError, match="matches no run folder"):
        expand_groups([f"bc:{tmp_path}/ppo-*"])


def test_aggregate_rows_give_iqm_success_and_reached_means() -> None:
    def record(success: bool, contacts: int = 0, time: float = 10.0) -> dict:
        return {"success": success, "collisions": contacts, "time_to_goal_s": time if success
                else float("nan"), "peak_joint_force_n": 1.0}  # fmt: skip

    records = {
        "a": [record(True), record(True, 1, 20.0), record(False)],
        "b": [record(True), record(False), record(False)],
        "fg": [record(True)] * 3,
    }
    rows = aggregate(records, {"fg": ["fg"], "x": ["a", "b"]}, resamples=100)
    fg, x = rows
    assert fg["success_iqm"] == 1.0 and fg["runs"] == 1
    assert x["runs"] == 2 and x["success_per_run"] == pytest.approx([2 / 3, 1 / 3])
    assert x["success_iqm"] == pytest.approx(0.5)
    assert x["contact_free_per_run"] == pytest.approx([1 / 3, 1 / 3])
    assert x["time_to_goal_s"] == pytest.approx(12.5) and x["time_to_goal_s_range"] == [10.0, 15.0]
