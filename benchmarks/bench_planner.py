"""Time the MR.CAP centroid planner per replanning step and per pure-simulation episode.

For N = 20, 50, 100, 200 steps (Ts = 160 s / N, so the run always lasts 160 s) four cases:

* ``exp1``: the paper's Exp 1 obstacles; the episode is the whole N-step loop (the paper's
  optimisation time: graph build, LM, command computation, motion).
* ``exp1 banded``: the same with ``FactorGraphParams.fast()`` (the banded solver: the same plans
  to rounding).
* ``no obstacles``: the same start and goal without obstacles (every step exits early, E = 0).
* ``no obstacle factors``: the exp1 sub-problems (same k, current position, previous plan) replayed
  on the same graph without its obstacle factors: the C++-only floor (priors and motion model).
  Its "episode" is the sum of its step times (planner only).

Both exp1 rows print the authors' C++ loop on this machine beside ours (-O3 build, median of
20 runs: 5.43 / 34.3 / 105 / 431 ms for N = 20 / 50 / 100 / 200) and the ratio. Episodes of the
two solvers alternate within each repeat; times are wall clock (median) and, as "cpu", process
time, which a machine shared with other jobs inflates less.

Usage: ``python benchmarks/bench_planner.py [--repeats 5] [--robots 4] [--json PATH]``; the
docs' table is ``--json docs/results/bench/planner.json`` rendered by ``make docs``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from policies.kinematic.pure_simulation import EXP1, KinematicResult, simulate, square_formation
from policies.planning.factor_graph import CentroidPlanner
from policies.planning.params import FactorGraphParams
from training.common.jsonio import write_json

HORIZONS = (20, 50, 100, 200)
TOTAL_TIME = 160.0  # s; N = 20 with the code's Ts = 8 s
CPP_ANCHOR_MS = {20: 5.43, 50: 34.3, 100: 105.0, 200: 431.0}
"""The authors' C++ loop (Exp 1, 4 robots, -O3, this machine), median total loop time."""
CASES = ("exp1", "exp1 banded", "no obstacles", "no obstacle factors")


@dataclass(frozen=True)
class Row:
    """One line of the table: times in ms."""

    N: int
    case: str
    step_median: float
    step_p95: float
    lm_iterations: float
    episode_median: float
    episode_cpu: float
    clearance: float

    @property
    def anchor(self) -> float | None:
        """The C++ anchor of an Exp 1 row, ms."""
        return CPP_ANCHOR_MS.get(self.N) if self.case.startswith("exp1") else None


def replay_without_obstacle_factors(
    result: KinematicResult, params: FactorGraphParams
) -> tuple[list[float], int]:
    """Re-solve every sub-problem of an obstacle run on the graph without obstacle factors."""
    planner = CentroidPlanner(params)
    times, iterations = [], 0
    previous_plan = result.reference_xy
    for k in range(params.N):
        step = planner.plan(
            k,
            result.centroid_poses[k, :2],
            previous_plan,
            result.reference_xy,
            result.u_ref_xy,
            no_obstacle=True,
        )
        times.append(step.solve_time_s)
        iterations += step.iterations
        previous_plan = result.plans_xy[k]
    return times, iterations


def min_clearance(result: KinematicResult, obstacles: np.ndarray) -> float:
    if len(obstacles) == 0:
        return float("nan")
    gaps = result.centroid_poses[:, None, :2] - obstacles[None]
    return float(np.linalg.norm(gaps, axis=-1).min())


def bench_horizon(N: int, repeats: int, robots: int, progress: tqdm) -> list[Row]:
    params = FactorGraphParams(N=N, Ts=TOTAL_TIME / N)
    runs = {
        "exp1": (params, np.asarray(EXP1.obstacles)),
        "exp1 banded": (FactorGraphParams.fast(N=N, Ts=TOTAL_TIME / N), np.asarray(EXP1.obstacles)),
        "no obstacles": (params, np.zeros((0, 2))),
    }
    formation = square_formation(robots)
    samples: dict[str, dict[str, list[float]]] = {
        case: {"steps": [], "episodes": [], "cpu": [], "iterations": [], "clearance": []}
        for case in CASES
    }
    for _ in range(repeats):
        for case, (case_params, obs) in runs.items():
            cpu = time.process_time()
            result = simulate(EXP1.start, EXP1.goal, obs, formation, case_params)
            cpu = time.process_time() - cpu
            record = samples[case]
            record["steps"] += list(result.solve_times_s)
            record["episodes"].append(result.loop_time_s)
            record["cpu"].append(cpu)
            record["iterations"].append(float(result.lm_iterations.sum()))
            record["clearance"].append(min_clearance(result, obs))
            if case == "exp1":
                cpu = time.process_time()
                times, iterations = replay_without_obstacle_factors(result, params)
                floor = samples["no obstacle factors"]
                floor["cpu"].append(time.process_time() - cpu)
                floor["steps"] += times
                floor["episodes"].append(sum(times))
                floor["iterations"].append(float(iterations))
                floor["clearance"].append(float("nan"))
        progress.update(1)
    return [
        Row(
            N=N,
            case=case,
            step_median=1e3 * float(np.median(record["steps"])),
            step_p95=1e3 * float(np.percentile(record["steps"], 95)),
            lm_iterations=float(np.median(record["iterations"])),
            episode_median=1e3 * float(np.median(record["episodes"])),
            episode_cpu=1e3 * float(np.median(record["cpu"])),
            clearance=float(np.median(record["clearance"])),
        )
        for case, record in samples.items()
    ]


def print_table(rows: list[Row], robots: int) -> None:
    header = (
        f"{'N':>4}  {'Ts (s)':>6}  {'case':<20} {'step median':>11} {'step p95':>9} "
        f"{'LM iters':>8} {'episode':>9} {'cpu':>9} {'C++':>7} {'x C++':>6} {'clearance':>9}"
    )
    print(f"\nMR.CAP planner, pure kinematic simulation, {robots} robots (times in ms)")
    print(header)
    print("-" * len(header))
    for row in rows:
        clearance = "-" if np.isnan(row.clearance) else f"{row.clearance:.3f} m"
        anchor, ratio = "-", "-"
        if row.anchor is not None:
            anchor, ratio = f"{row.anchor:g}", f"{row.episode_median / row.anchor:.2f}"
        print(
            f"{row.N:>4}  {TOTAL_TIME / row.N:>6.2f}  {row.case:<20} {row.step_median:>11.3f} "
            f"{row.step_p95:>9.3f} {row.lm_iterations:>8.0f} {row.episode_median:>9.2f} "
            f"{row.episode_cpu:>9.2f} {anchor:>7} {ratio:>6} {clearance:>9}"
        )
    print("LM iters: total per episode. 'no obstacle factors' episode = sum of its step times.")
    print("C++: the authors' loop on this machine (-O3); x C++ = our episode (wall) / theirs.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="episodes per case and N")
    parser.add_argument("--robots", type=int, default=4, help="robots in the formation")
    parser.add_argument("--horizons", type=int, nargs="+", default=list(HORIZONS))
    parser.add_argument("--json", help="also write the rows (and the C++ anchors) to this file")
    args = parser.parse_args()
    # Untimed warm-up episodes, so imports and first-call costs stay out of the numbers.
    for params in (FactorGraphParams(), FactorGraphParams.fast()):
        simulate(EXP1.start, EXP1.goal, EXP1.obstacles, square_formation(args.robots), params)
    rows: list[Row] = []
    with tqdm(total=args.repeats * len(args.horizons), desc="repeats x N") as progress:
        for N in args.horizons:
            rows += bench_horizon(N, args.repeats, args.robots, progress)
    print_table(rows, args.robots)
    if args.json:
        write_json(args.json, {
            "command": "bench_planner",
            "setting": {"repeats": args.repeats, "robots": args.robots,
                        "total_time_s": TOTAL_TIME},
            "cpp_anchor_ms": {str(n): v for n, v in CPP_ANCHOR_MS.items()},
            "rows": [{**dataclasses.asdict(row), "cpp_anchor_ms": row.anchor} for row in rows],
        })  # fmt: skip
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
