"""`mrcap bench`: tiny runs of every subcommand (1 repeat, few robots, few methods)."""

from __future__ import annotations

import csv
import json

import pytest

from training.cli.main import main
from training.experiments.paper import core as bench_core
from training.experiments.paper.kinematic import FIG4_METHODS
from training.experiments.paper.published import OBSTACLE_SETS, PAPER_TABLE1

TINY = ["--repeats", "1", "--warmup", "0", "--quiet"]


def load(folder, name: str) -> tuple[dict, list[dict]]:
    for suffix in ("json", "csv", "png"):
        assert (folder / f"{name}.{suffix}").stat().st_size > 0
    with open(folder / f"{name}.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return json.loads((folder / f"{name}.json").read_text()), rows


def without_times(value):
    """A JSON document with every wall-clock field removed."""
    if isinstance(value, dict):
        return {
            k: without_times(v)
            for k, v in value.items()
            if not k.startswith(("time_ms", "cpu_ms", "solve_ms", "ratio_to_fg", "fg_"))
            and k not in ("time_growth_pct", "robot_fit")
        }
    if isinstance(value, list):
        return [without_times(v) for v in value]
    return value


def test_table1_prints_ours_beside_the_paper(tmp_path, capsys):
    assert (
        main(["bench", "table1", *TINY, "--methods", "fg,mpc-c-g,mpc-p:g", "--out", str(tmp_path)])
        == 0
    )
    data, rows = load(tmp_path, "table1")
    by = {r["method"]: r for r in data["rows"]}
    assert set(by) == {"fg", "mpc-c:g", "mpc-p:g"} and len(rows) == 3
    assert by["fg"]["ratio_to_fg"] == 1.0 and by["fg"]["paper"] == {}
    assert by["mpc-c:g"]["paper"] == PAPER_TABLE1["mpc-c:g"]
    assert by["mpc-c:g"]["distance_to_goal_m"] < 0.01 and by["mpc-c:g"]["obstacle_free"]
    assert by["fg"]["distance_to_goal_m"] < 1e-3 and by["fg"]["obstacle_free"]
    assert by["fg"]["avg_deviation_m"] <= by["mpc-c:g"]["avg_deviation_m"]
    out = capsys.readouterr().out
    assert "Table I" in out and "34.93" in out and "MPC-P G" in out


def test_table1_is_deterministic_except_times(tmp_path):
    documents = []
    for name in ("a", "b"):
        assert (
            main(
                [
                    "bench",
                    "table1",
                    *TINY,
                    "--repeats",
                    "2",
                    "--methods",
                    "fg,mpc-p:g",
                    "--seed",
                    "3",
                    "--out",
                    str(tmp_path / name),
                ]
            )
            == 0
        )
        documents.append(json.loads((tmp_path / name / "table1.json").read_text()))
    assert without_times(documents[0]) == without_times(documents[1])
    assert all(row["repeats_identical"] for row in documents[0]["rows"])


def test_fig4_sweeps_robots_and_obstacle_sets(tmp_path, capsys):
    assert (
        main(
            [
                "bench",
                "fig4",
                *TINY,
                "--robots",
                "4,8",
                "--obstacles",
                "0,1",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data, rows = load(tmp_path, "fig4")
    cases = 2 * len(FIG4_METHODS)  # two robot counts, two obstacle sets, every method
    assert len(data["sweeps"]["robots"]) == cases and len(data["sweeps"]["obstacles"]) == cases
    assert len(rows) == 2 * cases
    assert data["obstacle_sets"]["1"] == [list(o) for o in OBSTACLE_SETS[1]]
    assert set(data["summary"]["robot_fit"]) == {"fg", "fg-fast", "mpc-c:g", "mpc-p:g", "hqp"}
    for variant in ("fg_fastest", "fg_fast_fastest"):
        assert set(data["summary"][variant]) == {"mpc-c:g", "mpc-p:g", "hqp"}
    by = {(r["obstacles"], r["method"]): r for r in data["sweeps"]["obstacles"]}
    for count in (0, 1):  # the banded solver plans the same path as GTSAM's
        fg, fast = by[count, "fg"], by[count, "fg-fast"]
        assert fast["solver_iterations"] == fg["solver_iterations"]
        assert fast["path_length_m"] == pytest.approx(fg["path_length_m"], abs=1e-9)
    assert set(data["summary"]["time_growth_pct"]["fg"]) == set()  # no 1->2 or 2->7 step here
    out = capsys.readouterr().out
    assert "against robots" in out and "obstacle sets" in out and "(38.4)" in out


def test_scalability_is_an_alias(tmp_path):
    assert (
        main(
            [
                "bench",
                "scalability",
                *TINY,
                "--robots",
                "4",
                "--obstacles",
                "1,2",
                "--methods",
                "fg,mpc-p:g",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data = json.loads((tmp_path / "fig4.json").read_text())
    assert set(data["summary"]["time_growth_pct"]["fg"]) == {"1_to_2"}


def test_table3_runs_the_closed_loop(tmp_path, capsys):
    assert main(["bench", "table3", *TINY, "--methods", "fg,mpc-c", "--out", str(tmp_path)]) == 0
    assert {r["method"] for r in json.loads((tmp_path / "table3.json").read_text())["rows"]} == {
        "fg",
        "mpc-c:g",
    }
    data, _ = load(tmp_path, "table3")
    by = {r["method"]: r for r in data["rows"]}
    for row in by.values():
        assert row["success"] and row["collisions"] == 0
        assert row["distance_to_goal_m"] <= 0.02
        assert row["path_length_m"] == pytest.approx(5.831, abs=0.05)
    assert by["fg"]["paper"]["max_inter_robot_error_m"] == 0.016
    assert "Table III" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["table1", "--methods", "nope"], "--methods"),
        (["fig4", "--obstacles", "3"], "known sets"),
        (["fig4", "--robots", "four"], "integers"),
        (["table1", "--repeats", "0"], "--repeats"),
    ],
)
def test_bad_arguments_exit_nonzero(tmp_path, argv, message, capsys):
    assert main(["bench", *argv, "--quiet", "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_interleave_orders_cases_by_seed():
    calls: list[str] = []
    cases = {key: (lambda key=key: calls.append(key) or {"time_ms": 1.0}) for key in "abcd"}
    bench_core.interleave(cases, repeats=3, warmup=1, seed=5, quiet=True, desc="")
    first = list(calls)
    calls.clear()
    bench_core.interleave(cases, repeats=3, warmup=1, seed=5, quiet=True, desc="")
    assert calls == first and first[:4] == list("abcd") and sorted(first[4:8]) == list("abcd")


def test_paired_ratio_is_the_median_of_per_repeat_ratios():
    a = [{"time_ms": t} for t in (2.0, 9.0, 3.0)]
    b = [{"time_ms": t} for t in (1.0, 3.0, 1.0)]
    assert bench_core.paired_ratio(a, b) == 3.0  # ratios 2, 3, 3 (not 14/5)


def test_hardware_runs_the_three_trials(tmp_path, capsys):
    assert (
        main(
            [
                "bench",
                "hardware",
                *TINY,
                "--methods",
                "fg",
                "--goal-tolerance",
                "0.008",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data, rows = load(tmp_path, "hardware")
    assert list(data["trials"]) == ["hw-disturbance", "hw-obstacles", "hw-failure"]
    assert len(rows) == 3
    for (trial,) in data["trials"].values():
        assert trial["success"] and trial["distance_to_goal_m"] < 0.01  # the paper's 1 cm
    assert "Fig. 5" in capsys.readouterr().out


def test_report_regenerates_tables_and_figures_from_the_json(tmp_path, capsys):
    assert main(["bench", "table1", *TINY, "--methods", "fg,mpc-p:g", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    (tmp_path / "table1.png").unlink()
    assert (
        main(["bench", "report", "--out", str(tmp_path), "--markdown", str(tmp_path / "bench.md")])
        == 0
    )
    markdown = (tmp_path / "bench.md").read_text()
    assert markdown.startswith("```text\nTable I") and "![table1](table1.png)" in markdown
    assert printed.split("\nwrote")[0] in markdown  # the same table, from the JSON
    assert (tmp_path / "table1.png").stat().st_size > 0
    assert main(["bench", "report", "--out", str(tmp_path / "empty")]) == 2
    earlier = tmp_path / "earlier"  # a result written when the key was spelled mpc-p-g
    earlier.mkdir()
    text = (tmp_path / "table1.json").read_text().replace('"mpc-p:g"', '"mpc-p-g"')
    (earlier / "table1.json").write_text(text)
    assert main(["bench", "report", "--out", str(earlier)]) == 0
    assert capsys.readouterr().out.split("\n\n![")[0] == markdown.split("\n\n![")[0]


def test_every_spelling_of_a_method_reads_as_its_key(capsys):
    assert [bench_core.method_key(s) for s in ("mpc-c", "mpc-c:g", "mpc-c-g", "MPC")] == [
        "mpc-c:g",
        "mpc-c:g",
        "mpc-c:g",
        "MPC",
    ]
    assert bench_core.method_key("mpc-c-gf-r0.5") == "mpc-c:gf-r0.5" in bench_core.METHODS
    assert bench_core.selected("mpc-p-g,fg", tuple(bench_core.METHODS)) == ["fg", "mpc-p:g"]
    assert "mpc-p-g is deprecated" in capsys.readouterr().err


def test_labels_and_colours_come_from_the_planner_factory():
    from policies.planning.factory import PLANNERS, planner_colour, planner_label

    for kind in PLANNERS.values():
        for method in kind.methods():
            row = bench_core.METHODS[method]
            assert row.label.removesuffix(" (ours)") == planner_label(method)
            assert row.colour == planner_colour(method)
    colours = [m.colour for m in bench_core.METHODS.values()]
    assert len(set(colours)) == len(colours)
