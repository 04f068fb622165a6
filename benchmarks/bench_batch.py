"""Team-steps/s of the single env, the batched world and VMAS, side by side in one run.

What each world simulates:

* MR.CAP (`mrcap/Transport-v0`): a rigid payload box pinned to I differential-drive robots
  (pivot joints with a force limit), each driven through traction joints from its wheel
  speeds, 5 Pymunk steps per env step, with the observation, reward terms, events and
  termination of the env.
* VMAS `transport`: 4 point-mass agents pushing a box (no joints; the agents touch the box),
  one physics step per env step.
* VMAS `joint_passage`: 2 agents jointed to a rod that must pass a gap in a wall, 10 physics
  substeps per env step.

Rows, for each team size and batch size B: the single env (`gym.make`, one team) once per team
size; the batched vector env (`gym.make_vec`, constant wheel action, `open`, grid formation
above 8 robots); the same world's physics alone (`BatchWorld.step_physics`) for the same
physics steps (per-team cost against raw physics), and the per-team rate at the largest B
against that at B = 256 (1.0: no cost per team grows with B); VMAS `transport` and
`joint_passage` with B worlds on the CPU at 4 robots (skipped with a message if `vmas` is not
installed; torch on `--vmas-threads` threads). Then: the per-team rate at the largest B against
B = 256 again (4 robots), the two timed in alternating blocks; the memory of 1024 teams of 4
robots (a fresh process); two worker processes against one (`SubprocBatchVecEnv`, timed in
alternating blocks); PPO's training steps/s (`PPO_SETTINGS`). Results go to a JSON file and a
plot.

Usage: `python benchmarks/bench_batch.py [--batch 1 16 64 256 1024] [--robots 4 16 64]
[--steps 50] [--vmas/--no-vmas] [--out docs/results/speed/bench_batch.json]
[--plot docs/speed-batch.png]`.
"""

from __future__ import annotations

import argparse
import functools
import gc
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import mrcap_env
from training.common.atomic import atomic_path
from training.common.jsonio import write_json
from training.learning.hyperparams import SAMPLE_EFFICIENT_PPO

WORLDS = {
    "mrcap": "payload box pinned to I differential-drive robots (pivot joints, traction "
    "joints, contacts with obstacles), 5 physics steps per env step",
    "vmas_transport": "4 point-mass agents pushing a box: no joints, contacts with the box, "
    "1 physics step per env step",
    "vmas_joint_passage": "2 agents jointed to a rod through a gap in a wall, 10 physics "
    "substeps per env step",
}


def _scenario(n_robots: int, traction: str = "coulomb") -> dict:
    return {
        "scenario": "open",
        "n_robots": n_robots,
        "formation": "grid" if n_robots > 8 else "square",
        "time_limit": 1e4,
        "traction": traction,
    }


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _best(rates: list[float]) -> float:
    """The median of the timed blocks (the machine is shared: single blocks are noisy)."""
    return float(np.median(rates))


def time_single(n_robots: int, steps: int) -> float:
    """Team-steps/s of the single env."""
    env = gym.make(mrcap_env.ENV_ID, **_scenario(n_robots))
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    rates = []
    for _ in range(3):
        started = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        rates.append(steps / (time.perf_counter() - started))
    return _best(rates)


def _vector_env(n_robots: int, batch: int, traction: str = "coulomb"):
    """The batched vector env, reset and stepped once, and its constant action."""
    env = gym.make_vec(
        mrcap_env.ENV_ID,
        num_envs=batch,
        vectorization_mode="vector_entry_point",
        **_scenario(n_robots, traction),
    )
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    env.step(action)
    return env, action


def time_batch(
    n_robots: int, batch: int, steps: int, traction: str = "coulomb"
) -> tuple[float, float]:
    """(team-steps/s of the vector env, team-steps/s of its physics alone)."""
    env, action = _vector_env(n_robots, batch, traction)
    world = env.unwrapped.world
    full, raw = [], []
    for _ in range(3):
        started = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        full.append(batch * steps / (time.perf_counter() - started))
        started = time.perf_counter()
        for _ in range(steps * world.substeps):
            world.step_physics()
        raw.append(batch * steps / (time.perf_counter() - started))
    env.close()
    return _best(full), _best(raw)


def per_team_scaling(rows: list[dict], n_robots: int, reference: int = 256) -> dict | None:
    """The batched rate per team at the largest B above `reference` against that at
    `reference`, for teams of `n_robots` (None if either B was not run)."""
    rates = {r["B"]: r["batched"] for r in rows if r["robots"] == n_robots}
    largest = max(rates)
    if reference not in rates or largest <= reference:
        return None
    return {
        "robots": n_robots,
        "B": largest,
        "B_reference": reference,
        "ratio": rates[largest] / rates[reference],
    }


def time_scaling(batch: int, reference: int, steps: int, rounds: int = 7) -> dict:
    """Per-team rate of `batch` teams of 4 robots against `reference` teams, timed in
    alternating blocks (`rounds` of each, as `time_processes`), so that the load of a shared
    machine drifts alike for both; the ratio is that of their medians."""
    envs = {b: _vector_env(4, b) for b in (reference, batch)}
    rates: dict[int, list[float]] = {b: [] for b in envs}
    for _ in range(rounds):
        for b, (env, action) in envs.items():
            started = time.perf_counter()
            for _ in range(steps):
                env.step(action)
            rates[b].append(b * steps / (time.perf_counter() - started))
    for env, _ in envs.values():
        env.close()
    return {
        "robots": 4,
        "B": batch,
        "B_reference": reference,
        "rates": {str(b): _best(r) for b, r in rates.items()},
        "ratio": _best(rates[batch]) / _best(rates[reference]),
        "round_ratios": [a / b for a, b in zip(rates[batch], rates[reference], strict=True)],
    }


def time_vmas(name: str, batch: int, steps: int) -> float | None:
    """Env-steps/s of a VMAS scenario with `batch` worlds on the CPU, or None without VMAS."""
    try:
        import torch
        import vmas
    except ImportError:
        return None
    env = vmas.make_env(name, num_envs=batch, device="cpu", continuous_actions=True, seed=0)
    env.reset()
    actions = [torch.full((batch, env.get_agent_action_size(a)), 0.5) for a in env.agents]
    env.step(actions)
    rates = []
    for _ in range(3):
        started = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        rates.append(batch * steps / (time.perf_counter() - started))
    return _best(rates)


def memory_per_team(n_robots: int, batch: int) -> dict:
    """Resident memory of `batch` teams after a reset, measured in a fresh process."""
    code = (
        "import gc, json, os, sys, gymnasium as gym, numpy as np, mrcap_env\n"
        "sys.path.insert(0, os.getcwd())\n"
        "from benchmarks.bench_batch import _rss_bytes, _scenario\n"
        "n, b = int(sys.argv[1]), int(sys.argv[2])\n"
        "gym.make_vec(mrcap_env.ENV_ID, num_envs=1, vectorization_mode='vector_entry_point',"
        " **_scenario(n)).reset(seed=0)\n"
        "gc.collect(); before = _rss_bytes()\n"
        "env = gym.make_vec(mrcap_env.ENV_ID, num_envs=b, vectorization_mode='vector_entry_point',"
        " **_scenario(n))\n"
        "env.reset(seed=0); env.step(np.zeros(env.action_space.shape, np.float32))\n"
        "gc.collect(); print(json.dumps({'rss_bytes': _rss_bytes() - before}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(n_robots), str(batch)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        cwd=Path(__file__).resolve().parents[1],  # the child imports `benchmarks.bench_batch`
    )
    rss = json.loads(out.stdout.strip().splitlines()[-1])["rss_bytes"]
    return {
        "robots": n_robots,
        "B": batch,
        "total_mib": rss / 2**20,
        "per_team_kib": rss / batch / 2**10,
    }


def _warmed_up(venv) -> np.ndarray:
    """Seed, reset and step an SB3 VecEnv three times; return its constant action."""
    venv.seed(0)
    venv.reset()
    action = np.full((venv.num_envs, venv.action_space.shape[0]), 0.5, np.float32)
    for _ in range(3):
        venv.step(action)
    return action


def _block_rate(venv, action: np.ndarray, steps: int) -> float:
    """Team-steps/s of `steps` steps of an SB3 VecEnv."""
    started = time.perf_counter()
    for _ in range(steps):
        venv.step(action)
    return venv.num_envs * steps / (time.perf_counter() - started)


def _step_rate(venv, steps: int) -> float:
    action = _warmed_up(venv)
    return _best([_block_rate(venv, action, steps) for _ in range(3)])


def time_processes(batch: int, steps: int, rounds: int = 7) -> dict:
    """SB3 VecEnv team-steps/s: `batch` teams in this process, in 1 and in 2 workers.

    The 1- and 2-worker VecEnvs are timed in alternating blocks (`rounds` of each), so that
    the load of a shared machine drifts alike for both; the ratio is that of their medians.
    """
    from training.learning.batch_vec_env import BatchVecEnv, SubprocBatchVecEnv

    make = functools.partial(BatchVecEnv, "open", batch, time_limit=1e4)
    here = make()
    in_process = _step_rate(here, steps)
    here.close()
    venvs = {p: SubprocBatchVecEnv(make, p) for p in (1, 2)}
    rates: dict[int, list[float]] = {p: [] for p in venvs}
    try:
        actions = {p: _warmed_up(venv) for p, venv in venvs.items()}
        for _ in range(rounds):
            for p, venv in venvs.items():
                rates[p].append(_block_rate(venv, actions[p], steps))
    finally:
        for venv in venvs.values():
            venv.close()
    one, two = _best(rates[1]), _best(rates[2])
    return {
        "robots": 4,
        "B_per_process": batch,
        "in_process": in_process,
        "one_process": one,
        "two_processes": two,
        "ratio": two / one,
        "round_ratios": [b / a for a, b in zip(rates[1], rates[2], strict=True)],
    }


PPO_SETTINGS = {
    "sample-efficient, single envs": [*SAMPLE_EFFICIENT_PPO, "batched=false"],
    "sample-efficient": SAMPLE_EFFICIENT_PPO,
    "defaults": [],
}
"""`mrcap train --algo ppo` settings timed by the benchmark (`--hp` items): the earlier
defaults on SB3's `DummyVecEnv` of single envs (what PPO ran on before the batched world) and
on the batched world, and today's defaults."""


def time_ppo(timesteps: int, label: str) -> dict:
    """`mrcap train --algo ppo` on `open` (twist) with the `PPO_SETTINGS[label]` overrides."""
    from training.cli.main import main
    from training.learning.hyperparams import hyperparams, parse_overrides

    settings = PPO_SETTINGS[label]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ppo"
        hp = ["eval.freq=1000000000", "eval.episodes=1", "checkpoint_freq=1000000000"]
        args = ["train", "--algo", "ppo", "--scenario", "open", "--action-mode", "twist",
                "--timesteps", str(timesteps), "--out", str(out), "--quiet"]  # fmt: skip
        args += [part for item in [*hp, *settings] for part in ("--hp", item)]
        if main(args) != 0:
            raise RuntimeError("mrcap train failed")
        result = json.loads((out / "result.json").read_text())
    merged = hyperparams("ppo", "open", parse_overrides(settings))
    return {
        "label": label,
        "hp": settings,
        "timesteps": result["timesteps"],
        "train_steps_per_s": result["train_steps_per_s"],
        "env_only_steps_per_s": result["env_only_steps_per_s"],
        "n_envs": merged["n_envs"],
        "batched": merged["batched"],
        **{k: merged["algo_kwargs"][k] for k in ("n_steps", "batch_size", "n_epochs")},
    }


def plot(results: dict, path: Path) -> None:
    """Team-steps/s against B, one line per world and team size (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = results["rows"]
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    styles = {"batched": ("o-", "MR.CAP batched"), "raw_physics": (":", "its space.step alone")}
    for key, (style, label) in styles.items():
        for n in sorted({r["robots"] for r in rows}):
            sub = [r for r in rows if r["robots"] == n]
            ax.plot(
                [r["B"] for r in sub], [r[key] for r in sub], style, label=f"{label}, {n} robots"
            )
    peers = {
        "vmas_transport": "VMAS transport (4 agents, no joints)",
        "vmas_joint_passage": "VMAS joint_passage (2 agents, jointed)",
    }
    for key, label in peers.items():
        sub = [r for r in rows if r["robots"] == 4 and r.get(key)]
        if sub:
            ax.plot([r["B"] for r in sub], [r[key] for r in sub], "s--", label=label)
    for n in sorted({r["robots"] for r in rows}):
        single = next(r["single"] for r in rows if r["robots"] == n)
        ax.axhline(single, color="grey", lw=0.6, ls="-.")
    ax.set(xscale="log", yscale="log", xlabel="teams per process B", ylabel="team-steps/s")
    ax.set_title("one process on a shared 2-core CPU (grey: the single env)", fontsize=9)
    ax.legend(fontsize=6.5, ncol=2)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, nargs="+", default=[1, 16, 64, 256, 1024])
    p.add_argument("--robots", type=int, nargs="+", default=[4, 16, 64])
    p.add_argument("--steps", type=int, default=30, help="env steps per timed block (3 blocks)")
    p.add_argument("--vmas", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--vmas-threads", type=int, default=1, help="torch threads for VMAS [1]")
    p.add_argument("--ppo-steps", type=int, default=65_536, help="PPO timesteps (0: skip)")
    p.add_argument("--out", default="docs/results/speed/bench_batch.json")
    p.add_argument("--plot", default="docs/speed-batch.png")
    args = p.parse_args()
    have_vmas = args.vmas and time_vmas("transport", 1, 1) is not None
    if args.vmas and not have_vmas:
        print("vmas is not installed (pip install 'mrcap-gym[peers]'): VMAS columns skipped")
    if have_vmas:
        import torch

        torch.set_num_threads(args.vmas_threads)
    results: dict = {
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_at_start": list(os.getloadavg()),
            "python": platform.python_version(),
        },
        "settings": {"steps_per_block": args.steps, "blocks": 3, "vmas_threads": args.vmas_threads},
        "worlds": WORLDS,
        "rows": [],
    }
    for n in args.robots:
        single = time_single(n, max(args.steps, 200))
        print(f"{n} robots: single env {single:,.0f} team-steps/s", flush=True)
        for batch in args.batch:
            gc.collect()
            full, raw = time_batch(n, batch, args.steps)
            row = {"robots": n, "B": batch, "single": single, "batched": full, "raw_physics": raw}
            row["vs_single"] = full / single
            row["cost_vs_physics"] = raw / full
            line = (
                f"  B={batch:5d}: {full:10,.0f} team-steps/s  x{full / single:5.1f} single  "
                f"cost {raw / full:4.2f}x raw physics"
            )
            if have_vmas and n == 4:
                for name in ("transport", "joint_passage"):
                    rate = time_vmas(name, batch, args.steps)
                    row[f"vmas_{name}"] = rate
                    line += f"  {full / rate:6.2f}x VMAS {name}"
            print(line, flush=True)
            results["rows"].append(row)
        scaling = per_team_scaling(results["rows"], n)
        if scaling:
            results.setdefault("scaling", []).append(scaling)
            print(
                f"  per-team rate at B={scaling['B']} against B={scaling['B_reference']}: "
                f"x{scaling['ratio']:.2f}",
                flush=True,
            )
    if 4 in args.robots and 256 in args.batch and max(args.batch) > 256:
        results["scaling_alternating"] = alt = time_scaling(max(args.batch), 256, args.steps)
        print(
            f"per-team rate at B={alt['B']} against B=256, 4 robots, alternating blocks: "
            f"x{alt['ratio']:.2f} (rounds {min(alt['round_ratios']):.2f}-"
            f"{max(alt['round_ratios']):.2f})",
            flush=True,
        )
    results["memory"] = memory_per_team(4, 1024)
    print(
        f"memory: 1024 teams of 4 robots {results['memory']['total_mib']:.0f} MiB "
        f"({results['memory']['per_team_kib']:.0f} KiB per team)",
        flush=True,
    )
    results["processes"] = procs = time_processes(256, args.steps)
    print(
        f"processes (B=256 each): 1 {procs['one_process']:,.0f}, 2 {procs['two_processes']:,.0f}"
        f" team-steps/s: x{procs['ratio']:.2f} (in-process {procs['in_process']:,.0f})",
        flush=True,
    )
    if args.ppo_steps:
        results["ppo"] = []
        for label in PPO_SETTINGS:
            ppo = time_ppo(args.ppo_steps, label)
            results["ppo"].append(ppo)
            base = results["ppo"][0]["train_steps_per_s"]
            print(
                f"PPO ({label}): {ppo['train_steps_per_s']:,.0f} env-steps/s "
                f"(env alone {ppo['env_only_steps_per_s']:,.0f}), "
                f"x{ppo['train_steps_per_s'] / base:.2f} the single envs",
                flush=True,
            )
    results["machine"]["load_average_at_end"] = list(os.getloadavg())
    out = Path(args.out)
    write_json(out, results)
    plot(results, Path(args.plot))
    print(f"wrote {out} and {args.plot}")


if __name__ == "__main__":
    main()
