"""Shared machinery of `mrcap bench`: the planners compared, a pure-simulation run, the
interleaved timing loop, medians and paired ratios, and the atomic JSON/CSV output.

Timing protocol: every case runs ``warmup`` times unrecorded, then ``repeats`` times. In each
repeat all cases run once, in an order drawn from the seed, so methods are interleaved in the
same process. A time is the median over repeats; a ratio to the factor graph is the median of
the per-repeat ratios (each pair measured close in time).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from mrcap_env.metrics import episode as metrics
from mrcap_env.scenario.presets import EXP1_PAPER_GOAL, EXP1_PAPER_START
from policies.kinematic.pure_simulation import square_formation
from policies.kinematic.run import KinematicTask, run
from policies.planning.factory import (
    canonical_method,
    make_planner,
    planner_colour,
    planner_label,
)
from policies.planning.params import FactorGraphParams
from policies.planning.protocol import Planner
from training.common.atomic import atomic_write
from training.common.jsonio import write_json

Run = dict[str, Any]
"""One measured run: metric name -> value (JSON-ready)."""


@dataclass(frozen=True)
class Method:
    """A centroid planner of the benchmark: the factor graph, an MPC or the HQP baseline."""

    key: str
    """Its key in `--methods` and the results: the planner's method (``mpc-c:g``), with a
    suffix for a variant of the benchmark's own (``fg-fast``, ``mpc-c:g-r0.5``)."""
    label: str
    planner_method: str = "fg"
    """The planner (`policies.planning.factory.PLANNERS`), e.g. ``fg`` or ``mpc-c:gf``; an MPC
    takes Table II's column and the factor graph's N, Ts and radii."""
    overrides: tuple[tuple[str, Any], ...] = ()
    """Factor-graph fields changed for this planner only (e.g. an MPC's safety radius)."""
    options: tuple[tuple[str, Any], ...] = ()
    """The planner's own fields (an MPC: `MPCParams` fields over Table II's column)."""
    own_colour: str | None = None
    """Its colour in the figures (hex) if not its planner's (`planner_colour`)."""

    @property
    def colour(self) -> str:
        """Its colour in the figures (hex)."""
        return self.own_colour or planner_colour(self.planner_method)

    def planner(self, params: FactorGraphParams) -> Planner:
        return make_planner(
            self.planner_method,
            dataclasses.replace(params, **dict(self.overrides)),
            dict(self.options),
        )


def _planner(method: str) -> Method:
    """A planner as the factory names and colours it; the factor graph is the paper's "ours"."""
    label = planner_label(method) + (" (ours)" if method == "fg" else "")
    return Method(method, label, method)


def _collision_radius(method: str, colour: str) -> Method:
    """An MPC with its obstacle constraint at the 0.5 m collision radius (safety radius 0)."""
    return Method(f"{method}-r0.5", f"{planner_label(method)}, R=0.5", method,
                  overrides=(("safety_radius", 0.0),), own_colour=colour)  # fmt: skip


FG = _planner("fg")
FG_FAST = Method(
    "fg-fast",
    f"{planner_label('fg')} banded",
    "fg",
    overrides=(("linear_solver", "BANDED_CHOLESKY"),),
    own_colour="#62b6e8",
)
"""The same factor graph and LM schedule on its banded normal equations
(`FactorGraphParams.fast`): the paper's plans to rounding, in a fraction of the time."""
FG_KEYS = (FG.key, FG_FAST.key)
METHODS: dict[str, Method] = {
    m.key: m
    for m in (
        FG,
        FG_FAST,
        *(_planner(m) for m in ("mpc-c:g", "mpc-c:gf", "mpc-p:g", "mpc-p:gf")),
        _collision_radius("mpc-c:g", "#7b3294"),
        _collision_radius("mpc-c:gf", "#c2a5cf"),
        _planner("hqp"),
    )
}
"""Every benchmarked planner. The ``-r0.5`` rows put MPC-C's obstacle constraint at the 0.5 m
collision radius instead of the factor graph's R = 0.75 m (a sensitivity check: see README)."""
# --------------------------------------------------------------------------- measuring


def kinematic_run(method: Method, obstacles: Sequence, robots: int) -> Run:
    """One Exp 1 pure-simulation run of a method (`policies.kinematic.run.run`), and its
    metrics: the paper's, against the reference index by index."""
    params = FactorGraphParams()
    task = KinematicTask(
        start=np.asarray(EXP1_PAPER_START, dtype=float),
        goal=np.asarray(EXP1_PAPER_GOAL, dtype=float),
        obstacles=_points(obstacles),
        formation=square_formation(robots),
    )
    out = run(task, method.planner(params), params)
    result, record = out.result, out.record
    xy, ref = result.centroid_poses[:, :2], result.reference_xy
    return {
        "time_ms": 1e3 * result.loop_time_s,
        "cpu_ms": 1e3 * result.loop_cpu_s,
        "solve_ms": 1e3 * record["solve_time_s"],
        "avg_deviation_m": metrics.average_deviation_indexed(xy, ref),
        "distance_to_goal_m": metrics.distance_to_goal(xy[-1], ref[-1]),
        "path_length_m": metrics.path_length(xy),
        "obstacle_free": not record["paper_collision"],
        "min_clearance_m": record["paper_min_obstacle_distance_m"],
        "formation_rotations": result.formation_rotations,
        "solver_iterations": record["solver_iterations"],
        "statuses": record["statuses"],
        "centroid_xy": record["centroid_xy"],
    }


def _points(obstacles: Sequence) -> np.ndarray:
    """Point obstacles (x, y) [m] as (M, 3) rows of radius 0."""
    xy = np.asarray(obstacles, dtype=float).reshape(-1, 2)
    return np.column_stack([xy, np.zeros(len(xy))])


def interleave(
    cases: dict[str, Callable[[], Run]],
    repeats: int,
    warmup: int,
    seed: int,
    quiet: bool,
    desc: str,
) -> dict[str, list[Run]]:
    """Run every case `warmup` times unrecorded, then `repeats` times in seeded random order."""
    rng = np.random.default_rng(seed)
    keys = list(cases)
    runs: dict[str, list[Run]] = {key: [] for key in keys}
    with tqdm(total=len(keys) * (warmup + repeats), desc=desc, unit="run", disable=quiet) as bar:
        for _ in range(warmup):
            for key in keys:
                cases[key]()
                bar.update()
        for _ in range(repeats):
            for index in rng.permutation(len(keys)):
                runs[keys[index]].append(cases[keys[index]]())
                bar.update()
    return runs


def summarize(runs: list[Run]) -> Run:
    """Median times over repeats; the other fields from the first repeat (they are determined).

    ``repeats_identical`` records whether every repeat gave the same non-time fields.
    """
    time_keys = [k for k in ("time_ms", "cpu_ms", "solve_ms") if k in runs[0]]
    first = {k: v for k, v in runs[0].items() if k not in time_keys}
    same = all({k: r[k] for k in first} == first for r in runs[1:])
    times = {k: [r[k] for r in runs] for k in time_keys}
    medians = {k: float(np.median(v)) for k, v in times.items()}
    return {
        **first,
        **medians,
        **{f"{k}_repeats": v for k, v in times.items()},
        "repeats_identical": same,
    }


def paired_ratio(numerator: list[Run], denominator: list[Run], key: str = "time_ms") -> float:
    """Median over repeats of numerator[r][key] / denominator[r][key]."""
    return float(np.median([a[key] / b[key] for a, b in zip(numerator, denominator, strict=True)]))


def check_counts(args: argparse.Namespace) -> None:
    if args.repeats < 1:
        raise ValueError(f"--repeats must be >= 1, got {args.repeats}")
    if args.warmup < 0:
        raise ValueError(f"--warmup must be >= 0, got {args.warmup}")


def setting(args: argparse.Namespace, **extra: Any) -> dict[str, Any]:
    return {"repeats": args.repeats, "warmup": args.warmup, "seed": args.seed, **extra}


def write_outputs(
    out: str, name: str, result: dict[str, Any], csv_rows: list[dict[str, Any]]
) -> None:
    folder = Path(out)
    write_json(folder / f"{name}.json", result)
    buffer = io.StringIO()
    fields = list(dict.fromkeys(k for row in csv_rows for k in row))
    writer = csv.DictWriter(buffer, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    writer.writerows(csv_rows)
    with atomic_write(folder / f"{name}.csv", "w") as f:
        f.write(buffer.getvalue())
    print(f"wrote {folder / name}.json, .csv, .png")


_DASHED = re.compile(r"(mpc-[cp])-(gf?)")
"""The earlier spelling of an MPC's key in `mrcap bench table1/fig4` (``mpc-c-g``)."""


def method_key(spelling: str) -> str:
    """A method's key (``mpc-c:g``) from any spelling `mrcap bench` took: the key itself, the
    planner's short name (``mpc-c``) or the earlier dashed key (``mpc-c-g``, ``mpc-c-g-r0.5``);
    an unknown spelling is returned as it is."""
    base, suffix = (spelling[:-5], "-r0.5") if spelling.endswith("-r0.5") else (spelling, "")
    if dashed := _DASHED.fullmatch(base):
        base = f"{dashed[1]}:{dashed[2]}"
    try:
        return canonical_method(base) + suffix
    except ValueError:
        return spelling


def with_method_keys(value: Any) -> Any:
    """A result read back (JSON) with every method spelled as its key (`method_key`), in dict
    keys and in text values, so results written under an earlier spelling read as today's."""
    if isinstance(value, dict):
        return {_as_key(k): with_method_keys(v) for k, v in value.items()}
    if isinstance(value, list):
        return [with_method_keys(v) for v in value]
    return _as_key(value) if isinstance(value, str) else value


def _as_key(text: str) -> str:
    key = method_key(text)
    return key if key in METHODS else text


def selected(spec: str, known: Sequence[str]) -> list[str]:
    """The methods of `known` that the comma-separated `spec` names, in `known`'s order.

    Each name may be spelled as `method_key` reads it; an earlier spelling prints a note.
    """
    given = [s.strip() for s in spec.split(",") if s.strip()]
    chosen = [method_key(s) for s in given]
    unknown = [s for s in chosen if s not in known]
    if unknown or not chosen:
        raise ValueError(f"--methods {spec!r}: choose from {','.join(known)}")
    for old, new in zip(given, chosen, strict=True):
        if _DASHED.match(old):
            print(f"note: --methods {old} is deprecated; it is spelled {new} now", file=sys.stderr)
    return [k for k in known if k in chosen]


def parse_ints(spec: str, name: str) -> list[int]:
    try:
        values = sorted({int(s) for s in spec.split(",") if s.strip()})
    except ValueError as error:
        raise ValueError(f"{name} {spec!r}: expected comma-separated integers") from error
    if not values or values[0] < 0:
        raise ValueError(f"{name} {spec!r}: expected non-negative integers")
    return values


def fmt_num(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-" if value is None else ("inf" if value > 0 else "nan")
    return format(value, fmt)


def fmt_yes(value: Any) -> str:
    return "-" if value is None else ("yes" if value else "no")


def fmt_statuses(counts: dict[str, int]) -> str:
    return ", ".join(f"{n} {s}" for s, n in counts.items())
