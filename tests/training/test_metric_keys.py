"""Every metric key a consumer shows is declared in `mrcap_env.metrics.spec.METRICS`."""

from __future__ import annotations

import dataclasses

import pytest

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.metrics.spec import METRIC_BY_KEY, WORLDS, group_keys, table_rows, world_keys
from mrcap_env.scenario.presets import make_scenario
from policies.catalog import make_policy
from training.cli.tables import TABLE_KEYS, format_record
from training.experiments import scoreboard, simulate
from training.experiments.paper import closed_loop, kinematic
from training.experiments.rollout import run_episode
from training.experiments.sweep.trials import METRIC_KEYS

COMPARISONS = {"ratio_to_fg", "fg_time_saving_pct", "fg_fast_time_saving_pct"}
"""Bench columns that compare two methods' runs: not a metric of one run."""
NOT_SCALARS = {"lm_iterations", "centroid_xy", "statuses"}
"""Per-step lists and the planner-status counts a kinematic record carries beside its metrics."""

SHOWN = {
    "evaluate table": [key for key, _, _ in TABLE_KEYS],
    "scoreboard ratios": list(scoreboard.RELATIVE.values()),
    "scoreboard means": list(scoreboard.MEANS.values()),
    "closed-loop runs": list(closed_loop.CLOSED_LOOP_KEYS),
    "table3 rows": list(closed_loop.TABLE3_ROWS),
    "table3 csv": [k for k in closed_loop.CSV_KEYS if k not in COMPARISONS],
    "table1 csv": [k for k in kinematic.TABLE1_CSV_KEYS if k not in COMPARISONS],
    "fig4 csv": [k for k in kinematic.FIG4_CSV_KEYS if k not in COMPARISONS],
    "simulate kinematic keys": [k for k in simulate.KINEMATIC_KEYS if k not in NOT_SCALARS],
    **{f"sweep {world}": list(keys) for world, keys in METRIC_KEYS.items()},
}


@pytest.mark.parametrize("consumer", SHOWN)
def test_every_key_a_consumer_shows_is_in_the_table(consumer: str) -> None:
    assert SHOWN[consumer], consumer
    assert [k for k in SHOWN[consumer] if k not in METRIC_BY_KEY] == []


def test_evaluate_shows_the_text_table_metrics_of_a_physics_rollout() -> None:
    assert TABLE_KEYS == table_rows(group_keys("episode", "run"))
    assert [k for k, _, _ in TABLE_KEYS][: len(group_keys("episode"))] == list(
        group_keys("episode")
    )


def test_the_sweep_columns_are_the_tables_world_keys() -> None:
    assert set(METRIC_KEYS) == set(WORLDS)
    assert all(METRIC_KEYS[world] == world_keys(world) for world in WORLDS)


def test_the_scoreboard_markdown_shows_fields_of_its_rows() -> None:
    records = {
        name: [
            {"seed": s, "success": True, "time_to_goal_s": 1.0 + s, "path_length_m": 2.0,
             "avg_deviation_m": 0.1, "distance_to_goal_m": 0.01, "collisions": 0,
             "peak_joint_force_n": 1.0, "policy_ms_per_step": 0.1, "policy_max_ms_per_step": 0.2}
            for s in range(3)
        ]
        for name in ("fg", "bc")
    }  # fmt: skip
    rows = scoreboard.score(records, "fg", resamples=10)
    assert {field for _, field, _ in scoreboard.MARKDOWN_COLUMNS} <= set(rows[0])
    assert {*scoreboard.RELATIVE, *scoreboard.MEANS} <= set(rows[0])
    table = scoreboard.markdown(rows, "fg", "t").splitlines()
    assert table[2].count("|") == table[3].count("|") == table[4].count("|")


def _scalar_keys(record: dict) -> set[str]:
    return {k for k, v in record.items() if isinstance(v, bool | int | float) and k != "seed"}


def test_a_kinematic_record_has_only_declared_metrics() -> None:
    run = simulate.run_kinematic(make_scenario("random", planner={"N": 4}), seed=3)
    assert _scalar_keys(run.record) <= set(METRIC_BY_KEY)
    assert set(world_keys("kinematic")) - {"solve_time_s", "solver_iterations"} <= set(run.record)
    text = format_record(run.record)
    assert all(label in text for _, label, _ in table_rows(run.record))


def test_a_physics_rollout_has_only_declared_metrics(tiny) -> None:
    scenario = dataclasses.replace(tiny, time_limit=0.5)
    env = TransportEnv(scenario)
    episode = run_episode(env, make_policy("zero", scenario), 0)
    env.close()
    assert _scalar_keys(episode.metrics) <= set(METRIC_BY_KEY)
    assert set(group_keys("episode", "run")) <= set(episode.metrics)
