"""Team-steps/s of the single env, the batched world and VMAS, side by side in one run.

For each team size and batch size B: the single env (`gym.make`, one team) once per team size;
the batched vector env (`gym.make_vec`, constant wheel action, `open`, grid formation above 8
robots); the same world's `space.step` alone for the same physics steps (per-team cost ratio);
VMAS `transport` and `joint_passage` with B worlds on the CPU (skipped with a message if
`vmas` is not installed). VMAS `transport` has no joints (robots push a box); `joint_passage`
has two robots jointed to a rod through a gap. Results go to a JSON file and a plot.

Usage: `python benchmarks/bench_batch.py [--batch 1 16 64 256 1024] [--robots 4 16 64]
[--steps 50] [--vmas/--no-vmas] [--out benchmarks/results/bench_batch.json]`.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import mrcap_env
from training.common.atomic import atomic_path, atomic_write


def _scenario(n_robots: int) -> dict:
    return {
        "scenario": "open",
        "n_robots": n_robots,
        "formation": "grid" if n_robots > 8 else "square",
        "time_limit": 1e4,
    }


def time_single(n_robots: int, steps: int) -> float:
    """Team-steps/s of the single env."""
    env = gym.make(mrcap_env.ENV_ID, **_scenario(n_robots))
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    started = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return steps / (time.perf_counter() - started)


def time_batch(n_robots: int, batch: int, steps: int) -> tuple[float, float]:
    """(team-steps/s of the vector env, team-steps/s of its raw `space.step`)."""
    env = gym.make_vec(
        mrcap_env.ENV_ID,
        num_envs=batch,
        vectorization_mode="vector_entry_point",
        **_scenario(n_robots),
    )
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    env.step(action)
    started = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    full = batch * steps / (time.perf_counter() - started)
    world = env.unwrapped.world
    started = time.perf_counter()
    for _ in range(steps * world.substeps):
        world.space.step(world.dt)
    raw = batch * steps / (time.perf_counter() - started)
    return full, raw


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
    started = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    return batch * steps / (time.perf_counter() - started)


def plot(results: list[dict], path: Path) -> None:
    """Team-steps/s against B, one line per world and team size (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for key, label in (("batched", "MR.CAP batched"), ("raw_physics", "Pymunk space.step")):
        for n in sorted({r["robots"] for r in results}):
            rows = [r for r in results if r["robots"] == n]
            ax.plot([r["B"] for r in rows], [r[key] for r in rows], "o-", label=f"{label}, {n} r")
    for key in ("vmas_transport", "vmas_joint_passage"):
        rows = [r for r in results if r["robots"] == 4 and r.get(key)]
        if rows:
            ax.plot([r["B"] for r in rows], [r[key] for r in rows], "s--", label=key)
    ax.set(xscale="log", yscale="log", xlabel="teams per process B", ylabel="team-steps/s")
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, nargs="+", default=[1, 16, 64, 256, 1024])
    p.add_argument("--robots", type=int, nargs="+", default=[4, 16, 64])
    p.add_argument("--steps", type=int, default=50, help="env steps per timed block")
    p.add_argument("--vmas", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--out", default="benchmarks/results/bench_batch.json")
    args = p.parse_args()
    results = []
    have_vmas = args.vmas and time_vmas("transport", 1, 1) is not None
    if args.vmas and not have_vmas:
        print("vmas is not installed (pip install 'mrcap-gym[peers]'): VMAS columns skipped")
    for n in args.robots:
        single = time_single(n, max(args.steps, 200))
        print(f"{n} robots: single env {single:,.0f} team-steps/s")
        for batch in args.batch:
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
            results.append(row)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(out, "w") as f:
        json.dump(results, f, indent=1)
    plot(results, out.with_suffix(".png"))
    print(f"wrote {out} and {out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
