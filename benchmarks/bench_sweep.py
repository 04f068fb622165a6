"""Wall time of one `mrcap sweep` with 1 and 2 Ray workers, and Ray's overhead per trial.

The sweep is an example space (default: the scaled-down Table II search of the factor graph,
24 parameter sets) with ``--seeds`` repeats of each run, so it is long enough to time. Cases:

* ``local``: the same sweep in this process, one trial after another (no Ray), the reference;
* ``ray, W worker(s)``: a local Ray with W CPUs. Ray is started (its start-up is reported
  apart), every worker is warmed up (imports, first calls), then the sweep is timed
  ``--repeats`` times, each into a fresh folder (nothing resumed).

Columns: the median wall time of the whole sweep (trials, CSV appends, the end-of-sweep
summary, plot and best file); the trials' median wall and CPU time; "cores" = Σ trial CPU time
/ sweep wall time, the cores the trials actually got (at most W; less when other processes
share the machine); "beyond" = (wall - Σ trial wall / W) / trials, the cost of a trial beyond
its own work; the speed-up over 1 worker. Ray's overhead per trial = "beyond" of 1 worker less
that of the local sweep; an empty Ray task's round trip is measured too. The load average
before and after is printed: on a machine that other jobs keep busy, 2 workers cannot reach 2x.

Usage: ``python benchmarks/bench_sweep.py [--space FILE] [--seeds 4] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from training.common.backend import ray_session, run_tasks
from training.experiments.sweep.run import run_sweep
from training.experiments.sweep.space import SweepSpace
from training.experiments.sweep.space_file import load_space

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Case:
    """One way of running the sweep, and what its timed repeats measured."""

    name: str
    workers: int
    walls: list[float] = dataclasses.field(default_factory=list)
    trial_walls: list[list[float]] = dataclasses.field(default_factory=list)
    trial_cpus: list[list[float]] = dataclasses.field(default_factory=list)
    startup_s: float = float("nan")

    def time(self, space: SweepSpace, backend: str) -> None:
        """One fresh sweep."""
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            result = run_sweep(space, out, backend=backend, workers=self.workers, quiet=True)  # type: ignore[arg-type]
            self.walls.append(time.perf_counter() - start)
        self.trial_walls.append([float(r["trial_wall_s"]) for r in result.rows])
        self.trial_cpus.append([float(r["trial_cpu_s"]) for r in result.rows])

    def median(self, of: str) -> float:
        runs = list(zip(self.walls, self.trial_walls, self.trial_cpus, strict=True))
        value = {
            "wall": lambda w, t, c: w,
            "trial": lambda w, t, c: statistics.median(t),
            "cpu": lambda w, t, c: statistics.median(c),
            "cores": lambda w, t, c: sum(c) / w,
            "beyond": lambda w, t, c: (w - sum(t) / self.workers) / len(t),
        }[of]
        return statistics.median(value(*run) for run in runs)


def _noop(context: None, item: int) -> int:
    return item


def empty_task_ms(count: int) -> float:
    """Mean round trip of an empty Ray task through `run_tasks` (ms)."""
    start = time.perf_counter()
    for _ in run_tasks(_noop, None, range(count)):
        pass
    return 1e3 * (time.perf_counter() - start) / count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--space", default=str(ROOT / "examples/sweeps/table2-fg.yaml"))
    parser.add_argument("--seeds", type=int, default=4, help="repeats of every run [4]")
    parser.add_argument("--repeats", type=int, default=3, help="timed sweeps per case [3]")
    parser.add_argument("--workers", default="1,2", help="Ray worker counts [1,2]")
    args = parser.parse_args()
    space = dataclasses.replace(load_space(args.space), seeds=tuple(range(args.seeds)))
    print(
        f"space {space.name} ({space.method}, {space.world}): {len(space.trials())} trials; "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; median of "
        f"{args.repeats} sweep(s) per case"
    )
    local = Case("local (no Ray)", 1)
    local.time(space, "local")  # warm-up: imports and first calls
    local.walls, local.trial_walls, local.trial_cpus = [], [], []
    for _ in range(args.repeats):
        local.time(space, "local")
    cases, noop = [local], float("nan")
    for workers in (int(w) for w in args.workers.split(",")):
        case = Case(f"ray, {workers} worker(s)", workers)
        start = time.perf_counter()
        with ray_session(None, workers):
            case.startup_s = time.perf_counter() - start
            warm = dataclasses.replace(space, seeds=(0,))
            Case("warm-up", workers).time(warm, "ray")  # every worker imports, first calls
            for _ in range(args.repeats):
                case.time(space, "ray")
            if workers == 1:
                noop = empty_task_ms(500)
        cases.append(case)

    one = next(c.median("wall") for c in cases if c.workers == 1 and c is not local)
    header = ("case", "wall s", "trial ms", "CPU ms", "cores", "beyond ms", "x 1 worker")
    print(f"{header[0]:<20}" + "".join(f"{h:>11}" for h in header[1:]))
    for c in cases:
        print(
            f"{c.name:<20}{c.median('wall'):>11.2f}{1e3 * c.median('trial'):>11.1f}"
            f"{1e3 * c.median('cpu'):>11.1f}{c.median('cores'):>11.2f}"
            f"{1e3 * c.median('beyond'):>11.2f}{one / c.median('wall'):>11.2f}"
        )
    ray_one = next(c for c in cases if c.workers == 1 and c is not local)
    extra = ray_one.median("beyond") - local.median("beyond")
    startups = ", ".join(f"{c.startup_s:.1f} s" for c in cases[1:])
    print(
        f"Ray's overhead per trial {1e3 * extra:.2f} ms (beyond, 1 worker less local); "
        f"empty-task round trip {noop:.2f} ms; Ray start-up {startups}; "
        f"load average {os.getloadavg()[0]:.1f} after"
    )


if __name__ == "__main__":
    main()
