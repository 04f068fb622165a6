"""Result tables in README.md and docs/*.md, rendered from the JSON the commands wrote.

A few blocks are rendered from the code's declarations instead (their renderers say which):
`cli` (docs/cli.md, from the `mrcap` parser through `docs_cli`), `scenario-fields`
(docs/scenarios.md, from the config docstrings), `metrics`, `env-ids`.

A generated table sits between two marker comments::

    <!-- table:NAME -->
    | ... the rendered Markdown ... |
    <!-- /table:NAME -->

``python -m training.experiments.docs_tables`` (``make docs``) rewrites every such block from the
JSON under ``docs/results/``; ``--check`` only reports the blocks that differ and exits 1, which
is what the test of the committed docs runs. To change a number, rerun the command that writes
its JSON (each renderer's docstring names it), then ``make docs``.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from mrcap_env.metrics.spec import markdown_reference
from training.experiments.paper.core import FG_KEYS, METHODS
from training.experiments.paper.kinematic import FIG4_METHODS

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"
BLOCK = re.compile(
    r"(<!-- table:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /table:(?P=name) -->)", re.S
)

Renderer = Callable[[Path], str]


def _load(results: Path, name: str) -> dict[str, Any]:
    return json.loads((results / name).read_text(encoding="utf-8"))


def _num(value: Any, fmt: str) -> str:
    """A number in `fmt`; "–" for a missing or non-finite value (JSON null)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return format(value, fmt)


def _exp(value: float) -> str:
    """A small distance in compact exponent form (3e-11), plain above 1e-3."""
    if value is None:
        return "–"
    return f"{value:.3f}" if abs(value) >= 1e-3 else f"{value:.0e}".replace("e-0", "e-")


def _yes(value: Any, yes: str = "✓", no: str = "✗") -> str:
    return "–" if value is None else (yes if value else no)


def _paper(ours: str, paper: Any, fmt: Callable[[Any], str]) -> str:
    """`ours (paper)`, or `ours` where the paper gives no number."""
    return ours if paper is None else f"{ours} ({fmt(paper)})"


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _table(header: Iterable[str], rows: Iterable[Iterable[str]]) -> str:
    header = list(header)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


# --------------------------------------------------------------------------- renderers


def table1(results: Path, name: str = "bench/table1.json") -> str:
    """Table I from ``mrcap bench table1 --out docs/results/bench``."""
    rows = []
    for r in _load(results, name)["rows"]:
        p = r["paper"]
        rows.append(
            [
                r["label"],
                _paper(_num(r["time_ms"], ".3g"), p.get("time_ms"), lambda v: f"{v:.2f}"),
                _num(r.get("ratio_to_fg"), ".2f"),
                _num(r.get("cpu_ms"), ".3g"),
                _paper(_num(r["avg_deviation_m"], ".3f"), p.get("avg_deviation_m"), str),
                _paper(_exp(r["distance_to_goal_m"]), p.get("distance_to_goal_m"), str),
                _paper(_num(r["path_length_m"], ".3f"), p.get("path_length_m"), str),
                _paper(_yes(r["obstacle_free"]), p.get("obstacle_free"), _yes),
                _num(r["min_clearance_m"], ".3f"),
            ]
        )
    header = ("method", "time [ms]", "× FG", "CPU [ms]", "deviation [m]", "goal [m]", "length [m]",
              "obstacle-free", "min clearance [m]")  # fmt: skip
    return _table(header, rows)


def _fig4_by(
    results: Path, axis: str, name: str = "bench/fig4.json"
) -> tuple[dict[str, Any], dict[int, dict[str, Any]]]:
    fig4 = _load(results, name)
    by: dict[int, dict[str, Any]] = {}
    for r in fig4["sweeps"][axis]:
        by.setdefault(r[axis], {})[r["method"]] = r
    return fig4, by


FIG4_LABELS = {k: METHODS[k].label.removesuffix(" (ours)") for k in FIG4_METHODS}
"""Fig. 4's methods and their column names (`core.METHODS`, from the planner factory)."""
FG_VARIANTS = FG_KEYS


def fig4_obstacles(results: Path, name: str = "bench/fig4.json") -> str:
    """Fig. 4, time against obstacle sets, from ``mrcap bench fig4 --out docs/results/bench``."""
    fig4, by = _fig4_by(results, "obstacles", name)
    paper = fig4["paper"]
    methods = [m for m in FIG4_LABELS if any(m in row for row in by.values())]
    others = [m for m in methods if m not in FG_VARIANTS]
    savers = [m for m in FG_VARIANTS if m in methods]
    rows = []
    for count, row in sorted(by.items()):
        cells = [str(count)] + [_num(row[m]["time_ms"], ".1f") for m in methods]
        for fg in savers:
            for m in others:
                ref = paper["fg_time_saving_pct"].get(m)
                counts = paper["counts"]
                ref_at = ref[counts.index(count)] if ref and count in counts else None
                saving = row[m][f"{fg.replace('-', '_')}_time_saving_pct"]
                cells.append(_paper(f"{saving:+.0f} %", ref_at, str))
        rows.append(cells)
    header = ["obstacles"] + [f"{FIG4_LABELS[m]} [ms]" for m in methods]
    header += [
        f"{FIG4_LABELS[fg]} saves vs {FIG4_LABELS[m]} (paper) [%]" for fg in savers for m in others
    ]
    return _table(header, rows)


def fig4_robots(results: Path, name: str = "bench/fig4.json") -> str:
    """Fig. 4, time against robots (5 obstacles), from ``mrcap bench fig4``."""
    fig4, by = _fig4_by(results, "robots", name)
    methods = [m for m in FIG4_LABELS if any(m in row for row in by.values())]
    rows = [
        [str(n)] + [_num(row[m]["time_ms"], ".1f") for m in methods]
        for n, row in sorted(by.items())
    ]
    fit = fig4["summary"]["robot_fit"]
    rows.append(["slope [ms/robot]"] + [_num(fit[m]["slope_ms_per_robot"], ".4f") for m in methods])
    return _table(["robots"] + [f"{FIG4_LABELS[m]} [ms]" for m in methods], rows)


def _ms(value: float) -> str:
    """Milliseconds: 3 significant digits, whole numbers from 100 on."""
    return _num(value, ".0f" if value >= 100 else ".3g")


def planner(results: Path) -> str:
    """The planner per N, from ``python benchmarks/bench_planner.py --json
    docs/results/bench/planner.json``."""
    rows = []
    for r in _load(results, "bench/planner.json")["rows"]:
        anchor = r.get("cpp_anchor_ms")
        rows.append(
            [
                str(r["N"]),
                r["case"],
                _num(r["step_median"], ".3f"),
                _num(r["lm_iterations"], ".0f"),
                _ms(r["episode_median"]),
                _ms(r["episode_cpu"]),
                _num(anchor, "g"),
                _num(r["episode_median"] / anchor if anchor else None, ".2f"),
                _num(r["episode_cpu"] / anchor if anchor else None, ".2f"),
            ]
        )
    header = ("N", "case", "step median [ms]", "LM iterations / episode", "episode [ms]",
              "episode CPU [ms]", "C++ [ms]", "× C++", "CPU × C++")  # fmt: skip
    return _table(header, rows)


HQP_BENCH = "bench-hqp"
"""Folder of the HQP rows of Table I and Fig. 4, measured beside FG (``--methods fg,hqp``)."""


def table1_hqp(results: Path) -> str:
    """Table I, FG and HQP, from ``mrcap bench table1 --methods fg,hqp --out
    docs/results/bench-hqp``."""
    return table1(results, f"{HQP_BENCH}/table1.json")


def fig4_hqp_obstacles(results: Path) -> str:
    """Fig. 4 against obstacle sets, FG and HQP, from ``mrcap bench fig4 --methods fg,hqp
    --out docs/results/bench-hqp``."""
    return fig4_obstacles(results, f"{HQP_BENCH}/fig4.json")


def fig4_hqp_robots(results: Path) -> str:
    """Fig. 4 against robots, FG and HQP, from the same run."""
    return fig4_robots(results, f"{HQP_BENCH}/fig4.json")


def table3(results: Path, name: str = "bench/table3.json") -> str:
    """Table III from ``mrcap bench table3 --out docs/results/bench``."""
    keys = (
        ("avg_deviation_m", "deviation [m]", ".2g"),
        ("max_inter_robot_error_m", "max inter-robot error [m]", ".2g"),
        ("path_length_m", "path [m]", ".3f"),
        ("distance_to_goal_m", "goal [m]", ".3f"),
    )
    rows = [
        [r["label"]]
        + [_paper(_num(r[k], fmt), r["paper"].get(k), str) for k, _, fmt in keys]
        + [_yes(r["success"], "yes", "no"), str(r["collisions"])]
        for r in _load(results, name)["rows"]
    ]
    return _table(["method", *(label for _, label, _ in keys), "success", "contacts"], rows)


def table3_noise(results: Path) -> str:
    """Table III with Gazebo-like noise, from ``mrcap bench table3 --noise gazebo --out
    docs/results/bench-noise``."""
    return table3(results, "bench-noise/table3.json")


def hardware(results: Path, name: str = "bench/hardware.json") -> str:
    """The Fig. 5 trials from ``mrcap bench hardware --out docs/results/bench``."""
    data = _load(results, name)
    below = data["paper"]["distance_to_goal_m_below"]
    rows = [
        [
            trial,
            r["label"],
            _num(r["distance_to_goal_m"], ".4f"),
            _yes(r["distance_to_goal_m"] < below),
            _num(r["max_inter_robot_error_m"], ".4f"),
            _num(r["avg_deviation_m"], ".3f"),
            _num(r["path_length_m"], ".3f"),
            _num(r["min_clearance_m"], ".3f"),
            str(r["collisions"]),
            _yes(r["success"], "yes", "no"),
        ]
        for trial, trial_rows in data["trials"].items()
        for r in trial_rows
    ]
    header = ("trial", "method", "goal [m]", f"< {below * 100:.0f} cm", "max inter-robot error [m]",
              "deviation [m]", "path [m]", "min clearance [m]", "contacts", "success")  # fmt: skip
    return _table(header, rows)


def hardware_noise(results: Path) -> str:
    """The Fig. 5 trials with Vicon-like noise, from ``mrcap bench hardware --noise vicon --out
    docs/results/bench-noise``."""
    return hardware(results, "bench-noise/hardware.json")


def scoreboard_pocket(results: Path) -> str:
    """FG against HQP on the dead end, from ``mrcap scoreboard --scenario pocket --policies
    fg,hqp --episodes 10 --seed 0 --out docs/results/scoreboard-pocket``."""
    data = _load(results, "scoreboard-pocket/scoreboard.json")
    rows = []
    for r in data["rows"]:
        low, high = r["success_ci95"]
        gap_low, gap_high = r["gap_ci95"]
        rows.append(
            [
                r["policy"],
                str(r["episodes"]),
                f"{r['success_rate']:.2f} [{low:.2f}, {high:.2f}]",
                f"{r['gap_to_reference']:+.2f} [{gap_low:+.2f}, {gap_high:+.2f}]",
                _num(r["distance_to_goal_m"], ".3f"),
                _num(r["contacts_per_episode"], ".1f"),
                _num(r["policy_ms_per_step"], ".2f"),
            ]
        )
    header = ("policy", "episodes", "success [95 % CI]", "gap to FG [95 % CI]",
              "dist. to goal [m]", "contacts", "ms / step")  # fmt: skip
    return _table(header, rows)


def scoreboard_random(results: Path, folder: str = "scoreboard-random") -> str:
    """The learners against the expert on 50 held-out layouts, from a `mrcap scoreboard
    --scenario random` command of docs/learned.md (``--out docs/results/FOLDER``)."""
    from training.experiments.scoreboard import markdown_table

    data = _load(results, f"{folder}/scoreboard.json")
    return markdown_table(data["rows"], data["reference"]).rstrip("\n")


SCOREBOARDS = (
    "scoreboard-random",
    "scoreboard-random-bc-seeds",
    "scoreboard-random-dagger",
    "scoreboard-random-slip",
    "scoreboard-random-slip-ppo",
    "scoreboard-random-ppo-vec",
    "scoreboard-random-dagger-seeds",
    "scoreboard-random-mappo",
    "scoreboard-random-failure-mappo",
)
"""The `random` scoreboards of docs/learned.md and docs/multi-agent.md: each folder's table has
the folder's name."""


def scoreboard_contacts(results: Path) -> str:
    """Mean peak joint force of the slip-tyre scoreboards' episodes, with and without a pole
    contact (``docs/results/scoreboard-random-slip*``)."""
    rows, shown = [], set()
    for folder in ("scoreboard-random-slip", "scoreboard-random-slip-ppo"):
        for policy, episodes in _load(results, f"{folder}/scoreboard.json")["episodes"].items():
            if policy in shown:  # the reference of both, on the same seeds
                continue
            shown.add(policy)
            touched = [e["peak_joint_force_n"] for e in episodes if e["collisions"]]
            clear = [e["peak_joint_force_n"] for e in episodes if not e["collisions"]]
            rows.append([f"`{policy}`", f"{len(touched)} of {len(episodes)}",
                         _num(_mean(touched), ".1f"), _num(_mean(clear), ".1f")])  # fmt: skip
    header = ("policy", "episodes with a contact", "peak force with a contact [N]",
              "peak force without [N]")  # fmt: skip
    return _table(header, rows)


def hardware_1cm(results: Path) -> str:
    """The Fig. 5 trials ending within 8 mm, from ``mrcap bench hardware --goal-tolerance 0.008
    --out docs/results/bench-goal-0.008``."""
    return hardware(results, "bench-goal-0.008/hardware.json")


CLOSED_LOOP_COLUMNS = (
    ("success", "success", None),
    ("distance_to_goal_m", "dist. to goal [m]", ".4f"),
    ("avg_deviation_m", "avg deviation [m]", ".3f"),
    ("max_inter_robot_error_m", "max inter-robot err. [m]", ".4f"),
    ("path_length_m", "path [m]", ".3f"),
    ("time_to_goal_s", "time to goal [s]", ".1f"),
    ("collisions", "contacts", "d"),
    ("min_clearance_m", "min clearance [m]", ".3f"),
    ("peak_joint_force_n", "peak joint force [N]", ".1f"),
    ("optimization_time_s", "planner time [s]", ".3f"),
)
"""Columns of the closed-loop table: episode metric key, label, format (None: yes/no)."""

CLOSED_LOOP_RUNS = tuple(
    (scenario, mode)
    for scenario in ("exp1", "exp2", "hw-disturbance", "hw-obstacles", "hw-failure", "open")
    for mode in ("paper", "continuous")
)


def closed_loop_cell(value: Any, fmt: str | None) -> str:
    """A closed-loop table cell: a number in `fmt`, or yes/no where `fmt` is None."""
    return _yes(value, "yes", "no") if fmt is None else _num(value, fmt)


def closed_loop(results: Path) -> str:
    """The expert on every fixed preset, from ``mrcap evaluate --policy fg --scenario NAME
    --mode MODE --seed 0 --json docs/results/closed-loop/NAME-MODE.json``."""
    rows = []
    for scenario, mode in CLOSED_LOOP_RUNS:
        record = _load(results, f"closed-loop/{scenario}-{mode}.json")["episodes"][0]
        cells = [scenario, mode]
        cells += [closed_loop_cell(record.get(key), fmt) for key, _, fmt in CLOSED_LOOP_COLUMNS]
        rows.append(cells)
    return _table(["scenario", "mode", *(label for _, label, _ in CLOSED_LOOP_COLUMNS)], rows)


def closed_loop_steps(results: Path) -> str:
    """The expert's time per step in closed loop, the paper's solver against the banded one,
    from ``python benchmarks/bench_closed_loop.py --out
    docs/results/speed/closed_loop_steps.json``."""
    rows: dict[tuple, dict[str, dict]] = {}
    for r in _load(results, "speed/closed_loop_steps.json")["rows"]:
        rows.setdefault((r["scenario"], r["mode"], r["seed"]), {})[r["setting"]] = r
    keys = ("first_step_ms", "first_corridor_ms", "slowest_later_step_ms", "mean_step_ms")
    cells = []
    for (scenario, mode, seed), by_setting in rows.items():
        paper, fast = by_setting.get("paper", {}), by_setting.get("fast", {})
        same = None
        if paper and fast:
            same = abs(paper["path_length_m"] - fast["path_length_m"]) <= 1e-6
        cells.append([scenario, mode, str(seed)]
                     + [f"{_num(paper.get(k), '.2f')} / {_num(fast.get(k), '.2f')}" for k in keys]
                     + [_yes(same, "yes", "no")])  # fmt: skip
    header = ("scenario", "mode", "seed", "first step [ms]", "of which the corridor [ms]",
              "slowest later step [ms]", "mean step [ms]", "same path length (1e-6 m)")  # fmt: skip
    return _table(header, cells)


MPC_P_METRICS = (
    ("distance_to_goal_m", ".4f"),
    ("avg_deviation_m", ".3f"),
    ("path_length_m", ".3f"),
)


def mpc_p_readings(results: Path) -> str:
    """MPC-P on Exp 1 under each reading of Table II's tolerances, from ``python
    benchmarks/bench_mpc_p_readings.py --out docs/results/bench/mpc_p_readings.json``."""
    return mpc_p_readings_table(_load(results, "bench/mpc_p_readings.json"))


def mpc_p_readings_table(data: dict[str, Any]) -> str:
    """The table of `bench_mpc_p_readings`' result, the paper's values in parentheses."""
    rows = []
    for r in data["rows"]:
        paper = data["paper"][r["algorithm"]] if r["reading"] == "paper" else {}
        rows.append([r["meaning"], f"MPC-P {r['algorithm']}",
                     *(_paper(_num(r[k], f), paper.get(k), str) for k, f in MPC_P_METRICS),
                     _yes(r["accepted"]), _yes(r["obstacle_free"]), str(r["solver_iterations"]),
                     _num(r["time_ms"], ".1f")])  # fmt: skip
    header = ("reading of Table II", "method", "goal [m]", "deviation [m]", "length [m]",
              f"goal < {data['accepted_goal_m']} m", "obstacle-free", "evaluations",
              "time [ms]")  # fmt: skip
    return _table(header, rows)


SPEED_BATCH = "speed/bench_batch.json"
BENCH_LEARNER = "speed/bench_learner.json"


def speed_batch(results: Path) -> str:
    """Team-steps/s of the single env, the batched world and VMAS, from ``python
    benchmarks/bench_batch.py --out docs/results/speed/bench_batch.json``."""
    rows = []
    for r in _load(results, SPEED_BATCH)["rows"]:
        cells = [str(r["robots"]), str(r["B"]), _num(r["single"], ",.0f"),
                 _num(r["batched"], ",.0f"), _num(r["vs_single"], ".1f"),
                 _num(r["cost_vs_physics"], ".2f")]  # fmt: skip
        for key in ("vmas_transport", "vmas_joint_passage"):
            rate = r.get(key)
            cells += [_num(rate, ",.0f"), _num(r["batched"] / rate if rate else None, ".2f")]
        rows.append(cells)
    header = ["robots", "B", "single env", "batched", "× single", "cost / raw physics",
              "VMAS transport", "× transport", "VMAS joint_passage", "× joint_passage"]  # fmt: skip
    return _table(header, rows)


def bench_learner(results: Path) -> str:
    """Env-steps/s of `ppo-vec` and SB3 PPO against the env alone, from ``python
    benchmarks/bench_learner.py --out docs/results/speed/bench_learner.json``."""
    return learner_table(_load(results, BENCH_LEARNER))


def learner_table(data: dict) -> str:
    """The table of `bench_learner` from the benchmark's record."""
    rows = []
    learners = [("`ppo-vec`", r) for r in data["ppo_vec"]]
    learners += [("SB3 PPO", {**r, "threads": 1}) for r in data["sb3_ppo"]]
    for name, r in sorted(learners, key=lambda item: item[1]["label"] != "defaults"):
        sizes = f"{r['n_envs']} × {r['n_steps']}, {r['n_epochs']} × {r['minibatch_size']}"
        rows.append(
            [name, r["label"], sizes, str(r["threads"]), _num(r["train_steps_per_s"], ",.0f"),
             _num(data["env_alone"][str(r["n_envs"])], ",.0f"), _num(r["vs_env_alone"], ".2f"),
             _num(r["env_only_steps_per_s"], ",.0f"), _num(100 * r["env_time_share"], ".0f")]
        )  # fmt: skip
    header = ["learner", "settings", "B × T, epochs × minibatch", "threads", "env-steps/s",
              "env alone (random actions)", "× env alone", "its env.step alone",
              "env share [%]"]  # fmt: skip
    return _table(header, rows)


def speed_batch_extras(results: Path) -> str:
    """Memory, worker processes and PPO from the same benchmark run as `speed_batch`."""
    data = _load(results, SPEED_BATCH)
    rows = []
    for scaling in data.get("scaling", []):
        rows.append(
            [f"per team, B = {scaling['B']} against B = {scaling['B_reference']} "
             f"({scaling['robots']} robots, the rows above)", f"{scaling['ratio']:.2f}×"]
        )  # fmt: skip
    alternating = data.get("scaling_alternating")
    if alternating:
        rounds = alternating["round_ratios"]
        rows.append(
            [f"per team, B = {alternating['B']} against B = {alternating['B_reference']} "
             f"({alternating['robots']} robots, alternating blocks)",
             f"{alternating['ratio']:.2f}× (blocks {min(rounds):.2f}–{max(rounds):.2f}×)"]
        )  # fmt: skip
    memory = data.get("memory")
    if memory:
        rows.append(
            [f"memory, {memory['B']} teams of {memory['robots']} robots",
             f"{memory['total_mib']:.0f} MiB ({memory['per_team_kib']:.0f} KiB per team)"]
        )  # fmt: skip
    procs = data.get("processes")
    if procs:
        rounds = procs.get("round_ratios")  # older files time the two one after the other
        spread = f"; blocks {min(rounds):.2f}–{max(rounds):.2f}×" if rounds else ""
        rows.append(
            [f"2 worker processes against 1 (B = {procs['B_per_process']} each)",
             f"{procs['ratio']:.2f}× ({procs['one_process']:,.0f} → "
             f"{procs['two_processes']:,.0f} team-steps/s{spread}; in-process "
             f"{procs['in_process']:,.0f})"]
        )  # fmt: skip
    runs = data.get("ppo") or []
    for ppo in [runs] if isinstance(runs, dict) else runs:  # older files: one run
        world = "the batched world" if ppo.get("batched", True) else "single envs"
        rate = f"{ppo['train_steps_per_s']:,.0f} env-steps/s"
        if isinstance(runs, list) and ppo is not runs[0]:
            rate += f", {ppo['train_steps_per_s'] / runs[0]['train_steps_per_s']:.2f}× the first"
        rows.append(
            [f"PPO, {ppo.get('label') or world} (n_envs {ppo['n_envs']}, n_steps "
             f"{ppo['n_steps']}, batch {ppo['batch_size']}, {ppo['n_epochs']} epochs)",
             f"{rate} (env alone {ppo['env_only_steps_per_s']:,.0f})"]
        )  # fmt: skip
    machine = data["machine"]
    load = machine["load_average_at_start"][0], machine["load_average_at_end"][0]
    rows.append(["load average of the machine (start, end)", f"{load[0]:.1f}, {load[1]:.1f}"])
    return _table(["measure", "value"], rows)


def metric_reference(results: Path) -> str:
    """Every episode metric, from its declaration (`mrcap_env.metrics.spec.METRICS`)."""
    return markdown_reference().rstrip("\n")


def env_ids(results: Path) -> str:
    """The registered Gymnasium ids, from their declaration (`mrcap_env.ENV_IDS`)."""
    from mrcap_env import DEFAULT_MAX_EPISODE_STEPS, ENV_ID, ENV_IDS, PRESETS, SHORT_TIME_LIMITS

    rows = [[f"`{ENV_ID}`", "any (`scenario=`)", "any (`action_mode=`)", "the scenario's",
             str(DEFAULT_MAX_EPISODE_STEPS)]]  # fmt: skip
    for env_id, args in ENV_IDS.items():
        kwargs = args["kwargs"]
        name = kwargs["scenario"]
        limit = kwargs.get("time_limit", PRESETS[name].time_limit)
        label = ""
        if "time_limit" in kwargs:
            short = SHORT_TIME_LIMITS.get(name) == limit and "-short-" in env_id
            label = " (short)" if short else " (training)"
        rows.append([
            f"`{env_id}`", f"`{name}`", kwargs.get("action_mode", "wheels"),
            _num(limit, ".0f") + label, str(args["max_episode_steps"]),
        ])  # fmt: skip
    return _table(["id", "scenario", "actions", "time limit [s]", "max_episode_steps"], rows)


def rl_zoo3(results: Path, name: str = "ecosystem/rl-zoo3-ppo-open-twist.json") -> str:
    """rl_zoo3 PPO's periodic evaluations (every 100k steps, those that reached the goal, the
    last), from ``python -m training.learning.zoo_results RUN --out docs/results/ecosystem/...``."""
    record = _load(results, name)
    evaluations = record["evaluations"]
    last = evaluations[-1]
    shown = [e for e in evaluations
             if e["timesteps"] % 100_000 == 0 or e["success_rate"] or e is last]  # fmt: skip
    rows = [
        [f"{e['timesteps']:,}", _num(e["mean_return"], ".1f"), _num(e["mean_length"], ".0f"),
         _num(None if e["success_rate"] is None else 100 * e["success_rate"], ".0f") + " %"]
        for e in shown
    ]  # fmt: skip
    return _table(["env steps", "eval return", "eval episode [steps]", "eval success"], rows)


def scenario_fields(results: Path) -> str:
    """Every scenario-file key, from the config docstrings (`field_docs.markdown_reference`)."""
    from mrcap_env.scenario.field_docs import markdown_reference

    return markdown_reference()


def seed_aggregates(results: Path, folder: str) -> str:
    """A scoreboard's rows over training seeds (IQM, stratified-bootstrap intervals), from a
    `mrcap scoreboard --policies 'KIND:runs/NAME-s*'` command (``--out docs/results/FOLDER``)."""
    from training.experiments.aggregate import markdown_table

    return markdown_table(_load(results, f"{folder}/scoreboard.json")["aggregates"]).rstrip("\n")


AGGREGATED = (
    "scoreboard-random-bc-seeds",
    "scoreboard-random-ppo-vec",
    "scoreboard-random-dagger-seeds",
    "scoreboard-random-mappo",
    "scoreboard-random-failure-mappo",
    "scoreboard-random-failure-other-mappo",
    "scoreboard-random-ippo",
)
"""Scoreboards of several training seeds per learner, rendered as `aggregates-FOLDER`."""


def tiers(results: Path) -> str:
    """The expert on every tier and variant, from `python -m training.experiments.tiers
    --out docs/results/tiers`."""
    from training.experiments.tiers import markdown_table

    return markdown_table(_load(results, "tiers/tiers.json")).rstrip("\n")


def cli(results: Path) -> str:
    """The reference of every `mrcap` command, from its parser (`docs_cli`; no results)."""
    from training.experiments.docs_cli import render_cli

    return render_cli()


TABLES: dict[str, Renderer] = {
    "cli": cli,
    "scenario-fields": scenario_fields,
    "metrics": metric_reference,
    "table1": table1,
    "fig4-obstacles": fig4_obstacles,
    "fig4-robots": fig4_robots,
    "planner": planner,
    "table1-hqp": table1_hqp,
    "fig4-hqp-obstacles": fig4_hqp_obstacles,
    "fig4-hqp-robots": fig4_hqp_robots,
    "table3": table3,
    "table3-noise": table3_noise,
    "hardware": hardware,
    "hardware-noise": hardware_noise,
    "scoreboard-pocket": scoreboard_pocket,
    **{folder: functools.partial(scoreboard_random, folder=folder) for folder in SCOREBOARDS},
    "scoreboard-contacts": scoreboard_contacts,
    "closed-loop-steps": closed_loop_steps,
    "mpc-p-readings": mpc_p_readings,
    "hardware-1cm": hardware_1cm,
    "closed-loop": closed_loop,
    "speed-batch": speed_batch,
    "speed-batch-extras": speed_batch_extras,
    "bench-learner": bench_learner,
    "env-ids": env_ids,
    "tiers": tiers,
    **{f"aggregates-{f}": functools.partial(seed_aggregates, folder=f) for f in AGGREGATED},
    "rl-zoo3": rl_zoo3,
}
"""Table name (the marker's NAME) -> renderer from the results folder."""


# --------------------------------------------------------------------------- blocks


def render_blocks(text: str, results: Path, tables: dict[str, Renderer] = TABLES) -> str:
    """`text` with every marked table block re-rendered; an unknown NAME raises KeyError."""

    def block(match: re.Match[str]) -> str:
        name = match["name"]
        if name not in tables:
            raise KeyError(f"table:{name}: no such table; known: {sorted(tables)}")
        return f"{match.group(1)}{tables[name](results)}\n{match.group(4)}"

    return BLOCK.sub(block, text)


def markdown_files(root: Path = ROOT) -> list[Path]:
    """README.md and every Markdown page under docs/."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def update(files: Iterable[Path], results: Path = RESULTS, *, write: bool = True) -> list[Path]:
    """Re-render the marked tables of `files`; return the files whose text changed."""
    changed = []
    for path in files:
        text = path.read_text(encoding="utf-8")
        new = render_blocks(text, results)
        if new != text:
            changed.append(path)
            if write:
                path.write_text(new, encoding="utf-8")
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report stale tables; exit 1")
    parser.add_argument("--results", default=str(RESULTS), help="folder of the JSON results")
    args = parser.parse_args(argv)
    changed = update(markdown_files(), Path(args.results), write=not args.check)
    for path in changed:
        verb = "is out of date with" if args.check else "rewritten from"
        print(f"{path.relative_to(ROOT)} {verb} {args.results}")
    return 1 if (args.check and changed) else 0


if __name__ == "__main__":
    sys.exit(main())
