"""Why MPC-P stops short of the goal: Table II's MPC-P under each reading the paper leaves open.

Runs MPC-P (G and GF) in the pure kinematic simulation of Exp 1 with Table II's weights and its
1e-2 tolerances, read in several ways (`READINGS`), beside a run solved to convergence (not
Table II's tolerances: the floor of the formulation). Prints a Markdown table of the paper's
Table I metrics and whether the run meets the acceptance rule of the paper's parameter search
(distance to goal < 0.06 m), as docs/paper.md renders it; writes them as JSON.

Usage: python benchmarks/bench_mpc_p_readings.py [--repeats 3]
[--out docs/results/bench/mpc_p_readings.json]
"""

from __future__ import annotations

import argparse

from mrcap_env.scenario.presets import EXP1_PAPER_OBSTACLES
from policies.planning.factory import planner_label
from training.common.jsonio import write_json
from training.experiments.docs_tables import mpc_p_readings_table
from training.experiments.paper.core import Method, interleave, kinematic_run, summarize
from training.experiments.paper.published import PAPER_TABLE1

ACCEPTED_GOAL_M = 0.06
"""The paper's parameter search kept a parameter set if its distance to goal was below this."""

READINGS: dict[str, tuple[str, dict]] = {
    "paper": ("error tolerance → stopval (the default)", {}),
    "no-stopval": ("error tolerance unused (MPC-P has no constraint)", {"error_tol": 0.0}),
    "goal-terminal": ("terminal target = the goal r_N", {"terminal_target": "goal"}),
    "converged": (
        "solved to convergence (ftol 1e-8, no stopval; not Table II)",
        {"error_tol": 0.0, "relative_tol": 1e-8, "absolute_tol": 1e-8},
    ),
}
"""Reading name -> (what it means, `MPCParams` fields over Table II's MPC-P column)."""

KEYS = ("distance_to_goal_m", "avg_deviation_m", "path_length_m", "obstacle_free",
        "solver_iterations", "time_ms")  # fmt: skip


def methods() -> dict[str, Method]:
    """MPC-P G and GF under every reading, keyed ``READING/ALGORITHM``."""
    return {
        f"{reading}/{algorithm}": Method(
            f"mpc-p:{algorithm.lower()}-{reading}",
            planner_label(f"mpc-p:{algorithm}"),
            f"mpc-p:{algorithm}",
            options=tuple(options.items()),
        )  # fmt: skip
        for reading, (_, options) in READINGS.items()
        for algorithm in ("G", "GF")
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each case")
    parser.add_argument("--seed", type=int, default=0, help="seed of the interleaving order")
    parser.add_argument("--out", default="docs/results/bench/mpc_p_readings.json")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    cases = {
        key: (lambda m=m: kinematic_run(m, EXP1_PAPER_OBSTACLES, 4)) for key, m in methods().items()
    }
    runs = interleave(cases, args.repeats, 1, args.seed, False, "MPC-P readings")
    rows = []
    for key, repeats in runs.items():
        reading, algorithm = key.split("/")
        run = summarize(repeats)
        rows.append({
            "reading": reading, "meaning": READINGS[reading][0], "algorithm": algorithm,
            **{k: run[k] for k in KEYS},
            "accepted": run["distance_to_goal_m"] < ACCEPTED_GOAL_M,
        })  # fmt: skip
    paper = {alg: PAPER_TABLE1[f"mpc-p-{alg.lower()}"] for alg in ("G", "GF")}
    command = f"python benchmarks/bench_mpc_p_readings.py --repeats {args.repeats}"
    result = {"command": command, "accepted_goal_m": ACCEPTED_GOAL_M, "paper": paper, "rows": rows}
    print(mpc_p_readings_table(result))
    write_json(args.out, result)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
