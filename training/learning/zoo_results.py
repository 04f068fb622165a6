"""The record of an rl_zoo3 run, as JSON for the docs: its periodic evaluations and wall time.

    python -m training.learning.zoo_results LOG_FOLDER/ppo/mrcap-Transport-open-twist-v0_1 \
        --out docs/results/ecosystem/rl-zoo3-ppo-open-twist.json

reads what `python -m rl_zoo3.train` wrote in its run folder: `evaluations.npz` (SB3's
`EvalCallback`: deterministic episodes every `--eval-freq` steps, with `is_success`) and the
`*.monitor.csv` files (the training episodes' wall time), and writes one record.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import numpy as np

from mrcap_env.errors import UsageError
from training.common.atomic import regular_target
from training.common.jsonio import write_json


def zoo_record(run: str | Path) -> dict[str, Any]:
    """The evaluations and training wall time of the rl_zoo3 run folder `run`.

    Raises:
        UsageError: `run` has no `evaluations.npz` (rl_zoo3 writes it with `--eval-freq` > 0).
    """
    run = Path(run)
    path = run / "evaluations.npz"
    if not path.is_file():
        raise UsageError(f"{run}: no evaluations.npz (an rl_zoo3 run folder with --eval-freq > 0)")
    with np.load(path) as data:
        steps, returns, lengths = data["timesteps"], data["results"], data["ep_lengths"]
        successes = data["successes"] if "successes" in data else None
    evaluations = [
        {
            "timesteps": int(steps[i]),
            "episodes": int(returns.shape[1]),
            "mean_return": float(returns[i].mean()),
            "mean_length": float(lengths[i].mean()),
            "success_rate": None if successes is None else float(np.mean(successes[i])),
        }
        for i in range(len(steps))
    ]
    wall, episodes = 0.0, 0
    for monitor in sorted(run.glob("*.monitor.csv")):
        with monitor.open(encoding="utf-8") as f:
            rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
        episodes += len(rows)
        wall = max([wall, *(float(r["t"]) for r in rows)])
    first = next((e["timesteps"] for e in evaluations if e["success_rate"]), None)
    return {
        "run": run.name,
        "evaluations": evaluations,
        "first_success_timesteps": first,
        "training_episodes": episodes,
        "wall_time_s": wall,
    }


def _output(text: str) -> str:
    """An argparse type: a file to write, nothing but a regular file there now."""
    try:
        regular_target(text)
    except UsageError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="the rl_zoo3 run folder (LOG_FOLDER/ALGO/ENV_ID_N)")
    parser.add_argument("--out", type=_output, required=True, help="the JSON file to write")
    parser.add_argument("--command", default=None, help="the rl_zoo3 command, recorded as is")
    args = parser.parse_args(argv)
    record = zoo_record(args.run)
    if args.command:
        record["command"] = args.command
    write_json(args.out, record)
    print(f"{len(record['evaluations'])} evaluations; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
