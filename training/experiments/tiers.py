"""The expert on every task tier and event variant, on the test seeds (docs/benchmark.md).

```
python -m training.experiments.tiers --episodes 50 --out docs/results/tiers
```

Runs the factor-graph expert (continuous mode) on the first `--episodes` test seeds of each
tier preset and its variants (`mrcap_env.protocol`), with the tiers' training horizons
(`mrcap_env.TRAINING_TIME_LIMITS`, the registered ids' episodes) and with the presets' own
900 s, and writes `tiers.json`: per tier and horizon the success, the contact-free success and
the time to the goal. A tier where the expert is not at 100 % is where a learner can beat it.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from mrcap_env import TRAINING_TIME_LIMITS
from mrcap_env.protocol import TEST_SEEDS, TIERS, VARIANTS
from training.common.jsonio import write_json
from training.experiments.aggregate import aggregate


def tier_presets() -> list[tuple[str, str]]:
    """(tier, preset) of every tier and variant, tier by tier."""
    return [(t, name) for t in TIERS for name in (t, *(f"{t}-{v}" for v in VARIANTS))]


def expert_on(preset: str, horizon: float | None, seeds: range, batch: int) -> dict[str, Any]:
    """The expert's episodes on `preset` (time limit `horizon` [s], None: the preset's)."""
    from training.experiments.scoreboard import batch_episodes

    overrides = () if horizon is None else (("time_limit", horizon),)
    records = []
    for first in range(seeds.start, seeds.stop, batch):
        chunk = tuple(range(first, min(first + batch, seeds.stop)))
        records += batch_episodes("fg", preset, "wheels", "continuous", overrides, chunk)
    row = aggregate({"fg": records}, {"fg": ["fg"]}, resamples=1000)[0]
    times = [r["time_to_goal_s"] for r in records if r["success"]]
    return {
        "preset": preset,
        "time_limit_s": horizon,
        "episodes": len(records),
        "success": row["success_iqm"],
        "success_ci95": row["success_ci95"],
        "contact_free": row["contact_free_iqm"],
        "contact_free_ci95": row["contact_free_ci95"],
        "time_to_goal_s": float(np.mean(times)) if times else math.nan,
        "time_to_goal_max_s": float(np.max(times)) if times else math.nan,
        "peak_joint_force_n": row["peak_joint_force_n"],
        "failed_seeds": [r["seed"] for r in records if not r["success"]],
    }


def run_tiers(episodes: int, out: Path, batch: int = 10, quiet: bool = False) -> dict[str, Any]:
    """The expert on every tier preset, with the training horizon and the preset's."""
    seeds = range(TEST_SEEDS.start, TEST_SEEDS.start + episodes)
    rows = []
    jobs = [(t, p, h) for t, p in tier_presets() for h in (TRAINING_TIME_LIMITS[t], None)]
    for tier, preset, horizon in tqdm(jobs, desc="tiers", unit="preset", disable=quiet):
        rows.append({"tier": tier, **expert_on(preset, horizon, seeds, batch)})
    result = {"policy": "fg", "mode": "continuous", "seeds": [seeds.start, seeds.stop - 1],
              "rows": rows}  # fmt: skip
    write_json(out / "tiers.json", result)
    return result


def markdown_table(result: dict[str, Any]) -> str:
    """The expert's tiers table (also rendered into docs/benchmark.md from the JSON)."""

    def pct(row: dict[str, Any], key: str) -> str:
        low, high = row[f"{key}_ci95"]
        return f"{row[key]:.0%} [{low:.0%}, {high:.0%}]"

    by_preset: dict[str, dict[Any, dict[str, Any]]] = {}
    for row in result["rows"]:
        by_preset.setdefault(row["preset"], {})[row["time_limit_s"]] = row
    lines = [
        "| preset | success, training horizon | success, 900 s | contact-free, 900 s "
        "| time to goal [s] (max) | peak joint force [N] |",
        "|---|---|---|---|---|---|",
    ]
    for preset, rows in by_preset.items():
        short = next(r for h, r in rows.items() if h is not None)
        full = rows[None]
        time = f"{full['time_to_goal_s']:.1f} ({full['time_to_goal_max_s']:.1f})"
        lines.append(
            f"| `{preset}` | {pct(short, 'success')} ({short['time_limit_s']:.0f} s) "
            f"| {pct(full, 'success')} | {pct(full, 'contact_free')} | {time} "
            f"| {full['peak_joint_force_n']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50, help="test seeds per preset [50]")
    parser.add_argument("--batch", type=int, default=10, help="teams per batched world [10]")
    parser.add_argument("--out", type=Path, default=Path("results/tiers"), help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.batch < 1:
        parser.error("--episodes and --batch must be positive")
    result = run_tiers(args.episodes, args.out, args.batch, args.quiet)
    print(markdown_table(result))
    print(f"wrote {args.out / 'tiers.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
