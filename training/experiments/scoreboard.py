"""`mrcap scoreboard`: every policy on the same seeded scenarios, scored against the expert.

```
mrcap scoreboard --scenario random --episodes 50 --seed 0 \\
                 --policies fg,bc:runs/bc-random,dagger:runs/dagger-random --out results/sb
```

Each policy runs episodes `seed .. seed + episodes - 1` of the scenario (a learned policy in
the action mode it was trained in, the others in `--action-mode`). The reference policy
(`--reference-policy`, default `fg`, run in `--mode`, default continuous) is added if missing. Writes
`scoreboard.md` (the table), `scoreboard.png` (the chart), `scoreboard.json` (every episode)
and, with `--gifs K`, animations of each learned policy's first K failures under `failures/`.

| column | definition |
|---|---|
| success [95 % CI] | success rate; percentile bootstrap over episodes (`--bootstrap` resamples) |
| gap to ref. [95 % CI] | success rate minus the reference's, paired bootstrap over the same seeds |
| time / path / deviation vs ref. | ratio of means over the seeds both reached the goal (n); no deviation ratio when the reference's is below 1 cm |
| deviation [m] | mean distance of the centroid to the initial straight path, all episodes |
| dist. to goal | mean final centroid-goal distance [m], all episodes |
| contacts | mean obstacle contacts per episode (`collisions`) |
| peak force | mean of each episode's peak payload-joint force [N] |
| ms / step | mean wall time of one policy call (the expert: planning and control) |
| max ms / step | the slowest call (the expert's replanning steps) |

A policy whose run folder is a glob (`ppo-vec:runs/ppo-random-s*`) runs every matching run (a
training seed each) and adds a row of aggregates over them (`training.experiments.aggregate`:
the IQM of success over the runs with a stratified-bootstrap interval over runs and layouts),
and `learning_curves.png` from their periodic evaluations.
"""  # noqa: E501

from __future__ import annotations

import math
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import policies.baselines  # noqa: F401  (registers random, zero)
import policies.learned.loaders  # noqa: F401  (registers the learned-policy specs)
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.envs.vector import TransportVectorEnv
from policies.batch import BatchPolicy, batch_policy
from policies.catalog import Policy, make_policy
from policies.learned.loaders import ALGOS as LEARNED
from policies.learned.loaders import spec_action_mode
from training.common.atomic import atomic_write
from training.common.backend import Backend, run_tasks
from training.common.jsonio import write_json
from training.common.plotting import write_animation
from training.common.scenarios import scenario_from
from training.experiments.aggregate import aggregate, expand_groups, learning_curves
from training.experiments.aggregate import markdown_table as aggregate_table
from training.experiments.rollout import run_batch_episodes, run_episode


class TimedPolicy:
    """Forwards to a policy and sums the wall time of its calls."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self.calls = 0
        self.time_s = 0.0
        self.max_s = 0.0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.policy, name)

    def reset(self, seed: int | None = None) -> None:
        self.policy.reset(seed=seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        started = time.perf_counter()
        action = self.policy(obs)
        spent = time.perf_counter() - started
        self.time_s += spent
        self.max_s = max(self.max_s, spent)
        self.calls += 1
        return action


def build(
    spec: str,
    scenario_name: str,
    action_mode: str,
    mode: str,
    *,
    overrides: tuple = (),
    render: bool = False,
) -> tuple[TransportEnv, TimedPolicy, str]:
    """Env and timed policy for `spec` (a learned policy in its own action mode)."""
    scenario = scenario_from(scenario_name, dict(overrides))
    mode_of_spec = spec_action_mode(spec) or action_mode
    env = TransportEnv(
        scenario, action_mode=mode_of_spec, render_mode="rgb_array" if render else None
    )
    policy = make_policy(spec, scenario, action_mode=mode_of_spec, mode=mode)
    return env, TimedPolicy(policy), mode_of_spec


_CACHE: dict[tuple, tuple[TransportEnv, TimedPolicy, str]] = {}
"""A process's envs and policies, by everything they were built from (a later scoreboard in the
same process may score the same spec on another scenario)."""


def _init(_: None = None) -> None:
    """A worker process: one torch thread (a worker per core)."""
    import torch

    torch.set_num_threads(1)


def episode(
    spec: str, scenario: str, action_mode: str, mode: str, overrides: tuple, seed: int
) -> dict[str, Any]:
    """One scored episode: the metric record plus the policy's time per call."""
    key = (spec, scenario, action_mode, mode, repr(overrides))  # values may be unhashable
    if key not in _CACHE:
        _CACHE[key] = build(spec, scenario, action_mode, mode, overrides=overrides)
    env, policy, _ = _CACHE[key]
    calls, spent, policy.max_s = policy.calls, policy.time_s, 0.0
    record = dict(run_episode(env, policy, seed).metrics)
    record["policy_ms_per_step"] = 1e3 * (policy.time_s - spent) / max(policy.calls - calls, 1)
    record["policy_max_ms_per_step"] = 1e3 * policy.max_s
    return record


_BATCH_CACHE: list[tuple[tuple, tuple[TransportVectorEnv, BatchPolicy]]] = []


def batch_episodes(
    spec: str, scenario: str, action_mode: str, mode: str, overrides: tuple, seeds: tuple
) -> list[dict[str, Any]]:
    """Scored episodes of `seeds`, run together as the teams of one batched world."""
    key = (spec, scenario, action_mode, mode, overrides, len(seeds))
    if not _BATCH_CACHE or _BATCH_CACHE[0][0] != key:
        sc = scenario_from(scenario, dict(overrides))
        mode_of_spec = spec_action_mode(spec) or action_mode
        env = TransportVectorEnv(len(seeds), sc, action_mode=mode_of_spec)
        team_policies = [make_policy(spec, sc, action_mode=mode_of_spec, mode=mode) for _ in seeds]
        _BATCH_CACHE[:] = [(key, (env, batch_policy(team_policies)))]
    env, policy = _BATCH_CACHE[0][1]
    records = []
    for ep in run_batch_episodes(env, policy, seeds):
        record = dict(ep.metrics)
        spent, peak = record.pop("policy_time_s"), record.pop("policy_max_s")
        record["policy_ms_per_step"] = 1e3 * spent / max(record["steps"], 1)
        record["policy_max_ms_per_step"] = 1e3 * peak
        records.append(record)
    return records


MAX_BOOTSTRAP = 100_000
"""Most bootstrap resamples (`--bootstrap`): an interval's Monte Carlo error shrinks as
1/sqrt(resamples), so beyond this it moves in the fourth digit while the time keeps growing
(about 1 s per policy here at this count)."""
_CHUNK_ELEMENTS = 1 << 22
"""Resampled values held at once (32 MiB): memory does not grow with `--bootstrap`."""


def bootstrap(values: np.ndarray, rng: np.random.Generator, resamples: int) -> tuple[float, float]:
    """95 % percentile interval of the mean of `values` (rows resampled with replacement),
    drawn in chunks of `_CHUNK_ELEMENTS` values."""
    values = np.asarray(values, dtype=float)
    chunk = max(1, _CHUNK_ELEMENTS // max(1, len(values)))
    means = np.concatenate([
        values[rng.integers(0, len(values), (min(chunk, resamples - k), len(values)))].mean(axis=1)
        for k in range(0, resamples, chunk)
    ])  # fmt: skip
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def _ratio(a: Sequence[float], b: Sequence[float]) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) == 0 or not np.isfinite(b).all() or b.mean() <= 0:
        return math.nan
    return float(a.mean() / b.mean())


MIN_DEVIATION = 0.01
"""Below this mean reference deviation [m] (a straight run) no deviation ratio is given."""

RELATIVE: dict[str, str] = {
    "relative_time_to_goal": "time_to_goal_s",
    "relative_path_length": "path_length_m",
    "relative_deviation": "avg_deviation_m",
}
"""Row field -> episode metric given as a ratio to the reference over the seeds both reached."""

MEANS: dict[str, str] = {
    "deviation_m": "avg_deviation_m",
    "distance_to_goal_m": "distance_to_goal_m",
    "contacts_per_episode": "collisions",
    "peak_joint_force_n": "peak_joint_force_n",
    "policy_ms_per_step": "policy_ms_per_step",
}
"""Row field -> episode metric given as its mean over the episodes where it is finite."""

MARKDOWN_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("time vs ref.", "relative_time_to_goal", "{:.2f}"),
    ("path vs ref.", "relative_path_length", "{:.2f}"),
    ("deviation vs ref.", "relative_deviation", "{:.2f}"),
    ("deviation [m]", "deviation_m", "{:.3f}"),
    ("both reached (n)", "both_succeeded", "{:d}"),
    ("dist. to goal [m]", "distance_to_goal_m", "{:.3f}"),
    ("contacts / ep.", "contacts_per_episode", "{:.2f}"),
    ("peak force [N]", "peak_joint_force_n", "{:.1f}"),
    ("ms / step", "policy_ms_per_step", "{:.3f}"),
    ("max ms / step", "policy_max_ms_per_step", "{:.1f}"),
)
"""(header, row field, format) of the Markdown table's columns after success and gap."""


def score(
    records: dict[str, list[dict[str, Any]]],
    reference: str,
    *,
    resamples: int = 2000,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """One row per policy: the table's statistics (records are per policy, in seed order)."""
    rng = np.random.default_rng(seed)
    ref = records[reference]
    ref_success = np.array([r["success"] for r in ref], dtype=float)
    ref_deviation = float(np.mean([r["avg_deviation_m"] for r in ref]))
    rows = []
    for spec, recs in records.items():
        success = np.array([r["success"] for r in recs], dtype=float)
        both = [i for i in range(len(recs)) if recs[i]["success"] and ref[i]["success"]]
        low, high = bootstrap(success, rng, resamples)
        gap = success - ref_success
        gap_low, gap_high = bootstrap(gap, rng, resamples)

        def rel(key: str, idx: list[int] = both, these: list = recs) -> float:
            return _ratio([these[i][key] for i in idx], [ref[i][key] for i in idx])

        def mean(key: str, these: list = recs) -> float:
            values = np.array([np.nan if r[key] is None else r[key] for r in these], dtype=float)
            values = values[np.isfinite(values)]
            return float(values.mean()) if len(values) else math.nan

        rows.append(
            {
                "policy": spec,
                "episodes": len(recs),
                "success_rate": float(success.mean()),
                "success_ci95": [low, high],
                "gap_to_reference": float(gap.mean()),
                "gap_ci95": [gap_low, gap_high],
                "both_succeeded": len(both),
                **{
                    field: math.nan
                    if key == "avg_deviation_m" and ref_deviation < MIN_DEVIATION
                    else rel(key)
                    for field, key in RELATIVE.items()
                },
                **{field: mean(key) for field, key in MEANS.items()},
                "policy_max_ms_per_step": float(
                    max((r.get("policy_max_ms_per_step", math.nan) for r in recs), default=math.nan)
                ),
                "failed_seeds": [r["seed"] for r in recs if not r["success"]],
            }
        )
    return rows


def markdown(rows: list[dict[str, Any]], reference: str, title: str) -> str:
    """The scoreboard as a Markdown table under a bold title."""
    return f"**{title}**\n\n" + markdown_table(rows, reference)


def markdown_table(rows: list[dict[str, Any]], reference: str) -> str:
    """The scoreboard's rows as a Markdown table (also rendered into docs/learned.md)."""

    def f(value: float, fmt: str) -> str:
        return "–" if value is None or not math.isfinite(value) else fmt.format(value)

    headers = [
        "policy",
        "success [95 % CI]",
        f"gap to {reference} [95 % CI]",
        *(header for header, _, _ in MARKDOWN_COLUMNS),
    ]
    lines = [
        "| " + " | ".join(headers) + " |",
        "|" + "---|" * len(headers),
    ]
    for r in rows:
        lo, hi = r["success_ci95"]
        glo, ghi = r["gap_ci95"]
        cells = [
            f"`{r['policy']}`",
            f"{r['success_rate']:.0%} [{lo:.0%}, {hi:.0%}]",
            f"{r['gap_to_reference']:+.0%} [{glo:+.0%}, {ghi:+.0%}]",
            *(f(r[field], fmt) for _, field, fmt in MARKDOWN_COLUMNS),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def chart(path: Path, rows: list[dict[str, Any]], title: str) -> None:
    """Success rate with its interval, and time / path / deviation relative to the reference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["policy"] for r in rows]
    x = np.arange(len(rows))
    fig, (a, b) = plt.subplots(1, 2, figsize=(max(8, 2.2 * len(rows)), 4), layout="constrained")
    rate = np.array([r["success_rate"] for r in rows])
    ci = np.array([r["success_ci95"] for r in rows])
    a.bar(x, rate, color="tab:blue")
    a.errorbar(x, rate, yerr=[rate - ci[:, 0], ci[:, 1] - rate], fmt="none", ecolor="k", capsize=4)
    a.set(xticks=x, ylim=(0, 1.05), ylabel="success rate (95 % bootstrap CI)", title=title)
    a.set_xticklabels(names, rotation=20, ha="right")
    width = 0.27
    for i, (key, label) in enumerate(
        (
            ("relative_time_to_goal", "time"),
            ("relative_path_length", "path"),
            ("relative_deviation", "deviation"),
        )
    ):
        values = np.array([r[key] for r in rows], dtype=float)
        b.bar(x + (i - 1) * width, np.nan_to_num(values), width, label=label)
    b.axhline(1.0, color="k", lw=0.8)
    b.set(xticks=x, ylabel="ratio to the reference (seeds both reached)")
    b.set_xticklabels(names, rotation=20, ha="right")
    b.legend()
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def _slug(spec: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", spec).strip("_")


def failure_gifs(
    spec: str,
    scenario: str,
    action_mode: str,
    mode: str,
    overrides: tuple,
    seeds: Sequence[int],
    out: Path,
) -> list[str]:
    """Animations of `spec` on `seeds` (re-run with rendering; episodes are deterministic)."""
    written = []
    env, policy, _ = build(spec, scenario, action_mode, mode, overrides=overrides, render=True)
    for seed in seeds:
        steps = run_episode(env, policy, seed).metrics["steps"]
        ep = run_episode(env, policy, seed, record=True, frame_every=max(10, steps // 120))
        path = out / "failures" / f"{_slug(spec)}_seed{seed}.gif"
        write_animation(path, ep.frames, fps=10)
        written.append(str(path))
    env.close()
    return written


def _task(_: None, job: tuple) -> dict[str, Any]:
    """One scoreboard episode as a task of `run_tasks`."""
    return episode(*job)


def _batch_task(_: None, job: tuple) -> list[dict[str, Any]]:
    """A batch of scoreboard episodes as a task of `run_tasks`."""
    return batch_episodes(*job)


def run_scoreboard(
    *,
    policies: Sequence[str],
    scenario: str = "random",
    episodes: int = 50,
    seed: int = 0,
    reference: str = "fg",
    mode: str = "continuous",
    action_mode: str = "wheels",
    overrides: dict[str, Any] | None = None,
    bootstrap: int = 2000,
    gifs: int = 0,
    backend: Backend = "local",
    workers: int = 1,
    address: str | None = None,
    out: str | Path = "results/scoreboard",
    quiet: bool = False,
    batch: int = 1,
) -> dict[str, Any]:
    """Score `policies` against `reference` on seeds `seed .. seed + episodes - 1`.

    Writes `scoreboard.md`, `scoreboard.png` and `scoreboard.json` under `out` (and failure
    animations of the learned policies, `gifs` each); the results do not depend on `backend`
    or `workers` (`training.common.backend.run_tasks`). `batch` > 1 runs consecutive seeds
    that many at a time as the teams of one batched world (a task each).
    """
    named = [s for s in policies if s]
    if reference not in named:
        named.insert(0, reference)
    groups = expand_groups(named)
    specs = list(dict.fromkeys(m for members in groups.values() for m in members))
    seeds = list(range(seed, seed + episodes))
    fixed = tuple((overrides or {}).items())
    if batch > 1:
        chunks = [tuple(seeds[i : i + batch]) for i in range(0, len(seeds), batch)]
        jobs: list[tuple] = [
            (spec, scenario, action_mode, mode, fixed, c) for spec in specs for c in chunks
        ]
    else:
        jobs = [(spec, scenario, action_mode, mode, fixed, s) for spec in specs for s in seeds]
    for spec in specs:  # fail fast on a bad spec, before any episode runs
        build(spec, scenario, action_mode, mode, overrides=fixed)
    if backend == "local" and workers in (None, 1) and "torch" in sys.modules:
        _init()  # a learned policy's episodes in this process, which is then the one worker
    started = time.perf_counter()
    results: list[Any] = [{}] * len(jobs)
    total = len(specs) * len(seeds)
    with tqdm(total=total, unit="ep", desc="scoreboard", disable=quiet) as bar:
        for index, record in run_tasks(
            _batch_task if batch > 1 else _task,
            None,
            jobs,
            backend=backend,
            address=address if backend == "ray" else None,
            workers=workers,
            initializer=_init,
        ):
            results[index] = record
            bar.update(len(record) if batch > 1 else 1)
    if batch > 1:
        results = [record for part in results for record in part]
    records = {spec: results[i * len(seeds) : (i + 1) * len(seeds)] for i, spec in enumerate(specs)}
    rows = score(records, reference, resamples=bootstrap, seed=seed)
    aggregates = aggregate(records, groups, resamples=bootstrap, seed=seed)
    title = (
        f"{scenario}, seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} episodes), "
        f"reference {reference} ({mode})"
    )
    out = Path(out)
    table = markdown(rows, reference, title)
    table += "\n**Over training seeds** (IQM over runs, stratified bootstrap over runs and "
    table += "layouts)\n\n" + aggregate_table(aggregates)
    curves = out / "learning_curves.png"
    if not learning_curves(curves, {g: m for g, m in groups.items() if g != reference}):
        curves = None
    with atomic_write(out / "scoreboard.md", "w") as f:
        f.write(table)
    chart(out / "scoreboard.png", rows, f"{scenario} ({len(seeds)} seeds)")
    animations = {}
    if gifs:
        for row in rows:
            learned = row["policy"].partition(":")[0] in LEARNED
            if learned and row["failed_seeds"]:
                animations[row["policy"]] = failure_gifs(
                    row["policy"], scenario, action_mode, mode, fixed,
                    row["failed_seeds"][:gifs], out,
                )  # fmt: skip
    result = {
        "scenario": scenario,
        "seeds": seeds,
        "reference": reference,
        "mode": mode,
        "rows": rows,
        "aggregates": aggregates,
        "episodes": records,
        "gifs": animations,
        "wall_time_s": time.perf_counter() - started,
    }
    write_json(out / "scoreboard.json", result)
    print(table)
    extra = f", {curves}" if curves else ""
    print(f"wrote {out / 'scoreboard.md'}, {out / 'scoreboard.png'}, {out / 'scoreboard.json'}"
          f"{extra}")  # fmt: skip
    return result
