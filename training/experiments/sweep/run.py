"""`mrcap sweep`: a parameter search or an evaluation sweep over a space file, run on Ray.

Steps:

1. read the space (`training.experiments.sweep.space`) and list its trials (parameter sets ×
   scenarios × seeds), then build every one of them in the driver, so a bad value is an error before
   anything runs;
2. open ``OUT/results.csv``; with ``resume`` the trials it already holds are skipped (a trial
   is identified by a hash of its method, world, parameters, scenario and seed, so editing the
   space keeps every finished trial that is still in it);
3. run the rest as Ray tasks (`training.common.backend.run_tasks`: a local Ray on this machine's
   cores, or ``address``), appending each finished trial to the CSV at once (one flushed line),
   with a progress bar; an interrupted sweep keeps everything finished;
4. aggregate per parameter set, print the summary, write ``configs.csv``, ``summary.json``,
   ``tradeoff.png`` (time vs distance to goal with the accepted region and the Pareto front)
   and ``best.yaml``, a scenario file with the best parameters for `mrcap simulate`.

Times measured while other trials run on the other cores are slower than on an idle machine;
an acceptance rule on time is best checked again with ``workers=1`` (or `mrcap bench`).
"""

from __future__ import annotations

import csv
import datetime
import io
import json
import math
import os
import socket
import time
from collections.abc import Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from training.common.atomic import atomic_write, regular_target
from training.common.backend import Backend, ray_session, run_tasks
from training.common.folder_lock import folder_lock
from training.common.jsonio import write_json
from training.experiments.sweep.report import (
    ConfigSummary,
    aggregate,
    best_config,
    format_summary,
    pareto_front,
    plot_tradeoff,
    write_best,
)
from training.experiments.sweep.space import MAX_TRIALS, SpaceError, SweepSpace, Trial
from training.experiments.sweep.space_file import load_space
from training.experiments.sweep.trials import METRIC_KEYS, run_trial, validate

RESULTS = "results.csv"
LOCK = ".sweep.lock"
"""The output folder's lock file: one sweep at a time writes a folder."""
ID_COLUMNS = ("trial_id", "config_id", "scenario", "seed")
TAIL_COLUMNS = (
    "accepted",
    "statuses",
    "overrides",
    "trial_wall_s",
    "trial_cpu_s",
    "worker",
    "finished_at",
)
"""Per-run columns after the swept parameters and the metrics. ``accepted``: every rule holds
on this run; ``overrides``: every parameter set (JSON); ``trial_wall_s`` and ``trial_cpu_s``:
the task's own wall and CPU time (s; less CPU than wall means the trial waited for a core);
``worker``: host:pid that ran it."""
_TEXT_COLUMNS = ("trial_id", "config_id", "scenario", "worker", "finished_at")


@dataclass(frozen=True)
class SweepResult:
    """What a sweep left: every finished run, the ranked parameter sets and the best one."""

    space: SweepSpace
    out: Path
    rows: list[dict[str, Any]]
    configs: list[ConfigSummary]
    best: ConfigSummary | None
    ran: int
    """Trials run in this call (the rest were resumed from the results file)."""
    complete: bool
    """Every trial of the space is in the results file."""


def columns(space: SweepSpace) -> list[str]:
    """The results file's header."""
    return [*ID_COLUMNS, *space.columns, *METRIC_KEYS[space.world], *TAIL_COLUMNS]


def run_sweep(
    space: SweepSpace | str | Path,
    out: str | Path,
    *,
    resume: bool = False,
    backend: Backend = "ray",
    address: str | None = None,
    workers: int | None = None,
    limit: int | None = None,
    quiet: bool = False,
    force: bool = False,
) -> SweepResult:
    """Run a sweep (see the module docstring); returns when every trial has run.

    Args:
        space: A parsed space or a space file.
        out: Output folder.
        resume: Continue ``out/results.csv``, skipping the trials it holds. Without it an
            existing non-empty results file is an error.
        backend: ``"ray"`` or ``"local"`` (this process, one trial at a time).
        address: Ray cluster address; None starts a local Ray (or uses a connected one).
        workers: Trials at once (local Ray: its CPUs; default every core).
        limit: Run at most this many trials now (the rest with ``resume`` later).
        quiet: No progress bar and no printed summary.
        force: Run a space of more than `MAX_TRIALS` trials.

    Raises:
        SpaceError: A bad space file or parameter value, or more than `MAX_TRIALS` trials
            without ``force`` (before anything runs).
        ValueError: An existing results file without ``resume``, or one of another space.
        UsageError: Another sweep holds ``out`` (its lock file ``out/.sweep.lock``).
    """
    if not isinstance(space, SweepSpace):
        space = load_space(space, METRIC_KEYS["kinematic"] + METRIC_KEYS["physics"])
    _check_metrics(space)
    count = space.trial_count
    if count > MAX_TRIALS and not force:
        raise SpaceError(f"{space.source}: lists {count:,} trials, above the {MAX_TRIALS:,} a "
                         "sweep runs without --force (MAX_TRIALS)")  # fmt: skip
    out = Path(out)
    trials = space.trials()
    validate(space, trials)
    with folder_lock(out, LOCK, "mrcap sweep"):
        return _run_locked(space, trials, out, resume, backend, address, workers, limit, quiet)


def _run_locked(
    space: SweepSpace,
    trials: list[Trial],
    out: Path,
    resume: bool,
    backend: Backend,
    address: str | None,
    workers: int | None,
    limit: int | None,
    quiet: bool,
) -> SweepResult:
    log = ResultsLog(out / RESULTS, columns(space), resume=resume)
    todo = [t for t in trials if t.trial_id not in log.finished]
    if limit is not None:
        todo = todo[: max(0, limit)]
    _copy_space(space, out)
    with ray_session(address, workers) if backend == "ray" and todo else nullcontext():
        start = time.perf_counter()
        bar = tqdm(
            total=len(todo),
            desc=f"sweep {space.name}",
            unit="trial",
            disable=quiet,
            dynamic_ncols=True,
        )
        accepted = 0
        with bar:
            tasks = run_tasks(_task, space, todo, backend=backend, address=address, workers=workers)
            try:
                for index, result in tasks:
                    row = _row(space, todo[index], result)
                    log.append(row)
                    accepted += bool(row["accepted"])
                    bar.set_postfix(accepted=accepted, refresh=False)
                    bar.update()
            finally:
                tasks.close()  # cancel what is queued while Ray is still up
        wall = time.perf_counter() - start
    ids = {t.trial_id for t in trials}
    rows = [r for r in log.rows() if r["trial_id"] in ids]
    configs = aggregate(space, rows, METRIC_KEYS[space.world])
    best = best_config(configs)
    result = SweepResult(
        space=space,
        out=out,
        rows=rows,
        configs=configs,
        best=best,
        ran=len(todo),
        complete=len(rows) == len(trials),
    )
    if backend == "local":
        count = workers or 1
    else:
        count = workers or (None if address else os.cpu_count())
    where = f"{count or 'all'} worker(s) ({'Ray' if backend == 'ray' else 'local'}"
    where += f" at {address})" if address else ")"
    _write_outputs(result, len(trials), wall, where, count != 1, quiet)
    return result


def _check_metrics(space: SweepSpace) -> None:
    """The rules, objective and plot may only name metrics of the space's world."""
    keys = METRIC_KEYS[space.world]
    names = {
        "accept": [r.metric for r in space.accept],
        "objective": [space.objective.metric],
        "plot": list(space.plot),
    }
    for key, metrics in names.items():
        for metric in metrics:
            if metric not in keys:
                raise SpaceError(
                    f"{space.source}: {key}: {metric!r} is not a metric of the "
                    f"{space.world} world; known: {', '.join(keys)}"
                )


_warm = False
"""Whether this process has run a trial (imports done, first-call costs paid)."""


def _task(space: SweepSpace, trial: Trial) -> dict[str, Any]:
    """A Ray task: one trial, with its own wall time and where it ran.

    A kinematic trial, whose time is the paper's optimisation time of a few tens of ms, is run
    once unrecorded first in each fresh process, so no trial pays the worker's first-call costs.
    """
    global _warm
    if not _warm and space.world == "kinematic":
        run_trial(space, trial)
    _warm = True
    start, cpu = time.perf_counter(), time.process_time()
    result = run_trial(space, trial)
    result["trial_wall_s"] = time.perf_counter() - start
    result["trial_cpu_s"] = time.process_time() - cpu
    result["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return result


def _row(space: SweepSpace, trial: Trial, result: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {
        "trial_id": trial.trial_id,
        "config_id": trial.config_id,
        "scenario": trial.scenario,
        "seed": trial.seed,
        **trial.values,
    }
    row.update({k: result.get(k) for k in METRIC_KEYS[space.world]})
    row["accepted"] = space.accepted([result])
    row.update(
        statuses=result.get("statuses", {}),
        overrides=trial.overrides,
        trial_wall_s=result["trial_wall_s"],
        trial_cpu_s=result["trial_cpu_s"],
        worker=result["worker"],
        finished_at=datetime.datetime.now().isoformat(timespec="seconds"),
    )
    return row


def _copy_space(space: SweepSpace, out: Path) -> None:
    """Keep the space file beside its results (the first time only)."""
    target = out / f"space{space.source.suffix or '.yaml'}"
    if space.source.is_file() and not target.exists():
        with atomic_write(target, "w") as f:
            f.write(space.source.read_text(encoding="utf-8"))


# --------------------------------------------------------------------------- results file


class ResultsLog:
    """The append-only results CSV: one line per finished trial, flushed at once.

    Cells are JSON (numbers, ``true``/``false``, ``NaN``, lists and mappings) except the text
    columns. A line cut short by a crash is dropped on resume.
    """

    def __init__(self, path: Path, header: Sequence[str], *, resume: bool) -> None:
        self.path, self.header = regular_target(path), list(header)
        self._rows: list[dict[str, Any]] = []
        if path.exists() and path.stat().st_size > 0:
            if not resume:
                raise ValueError(
                    f"{path} exists: pass --resume to continue that sweep, or choose another --out"
                )
            self._rows = self._read()
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", newline="", encoding="utf-8") as f:
                csv.writer(f).writerow(self.header)
        self.finished = {r["trial_id"] for r in self._rows}

    def _read(self) -> list[dict[str, Any]]:
        text = self.path.read_text(encoding="utf-8")
        if not text.endswith("\n"):  # a line cut short by a crash: drop it
            text = text[: text.rfind("\n") + 1]
            with open(self.path, "w", newline="", encoding="utf-8") as f:
                f.write(text)
        reader = csv.reader(io.StringIO(text))
        header = next(reader, [])
        if header != self.header:
            raise ValueError(
                f"{self.path} was written by a different space (its columns "
                f"differ); use another --out"
            )
        rows: dict[str, dict[str, Any]] = {}
        for cells in reader:
            if len(cells) == len(header):
                row = _decode_row(self.header, cells)
                rows.setdefault(row["trial_id"], row)  # a trial written twice counts once
        return list(rows.values())

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row and flush it to the OS (a killed sweep keeps it); a trial already in
        the file is not written again."""
        if row["trial_id"] in self.finished:
            return
        line = io.StringIO()
        csv.writer(line).writerow([_encode(row.get(c)) for c in self.header])
        with open(self.path, "a", newline="", encoding="utf-8") as f:
            f.write(line.getvalue())
        self._rows.append(dict(row))
        self.finished.add(row["trial_id"])

    def rows(self) -> list[dict[str, Any]]:
        return list(self._rows)


def _encode(value: Any) -> str:
    if isinstance(value, str):
        return value
    return json.dumps(value, default=str)


def _decode_row(header: Sequence[str], cells: Sequence[str]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for column, cell in zip(header, cells, strict=True):
        if column in _TEXT_COLUMNS:
            row[column] = cell
            continue
        try:
            value = json.loads(cell)
        except json.JSONDecodeError:
            value = cell
        row[column] = value
    return row


# --------------------------------------------------------------------------- outputs


def _write_outputs(
    result: SweepResult, trials: int, wall_s: float, workers: str, parallel: bool, quiet: bool
) -> None:
    space, out, configs = result.space, result.out, result.configs
    overrides = {r["config_id"]: r["overrides"] for r in result.rows}
    _write_configs(out / "configs.csv", space, configs)
    x, y = space.plot
    front = pareto_front([[c.means.get(x, math.nan), c.means.get(y, math.nan)] for c in configs])
    summary = {
        "space": space.name,
        "method": space.method,
        "world": space.world,
        "trials": trials,
        "finished": len(result.rows),
        "ran": result.ran,
        "complete": result.complete,
        "wall_time_s": wall_s,
        "workers": workers,
        "accept": [str(r) for r in space.accept],
        "objective": str(space.objective),
        "accepted": sum(c.accepted for c in configs),
        "parameter_sets": len(configs),
        "pareto_front": [configs[i].config_id for i in front],
        "best": None
        if result.best is None
        else {
            "config_id": result.best.config_id,
            "values": result.best.values,
            "overrides": overrides[result.best.config_id],
            "objective": result.best.objective,
            "means": result.best.means,
        },
    }
    write_json(out / "summary.json", summary)
    if configs:
        plot_tradeoff(out / "tradeoff.png", space, configs)
    written = ["results.csv", "configs.csv", "summary.json"] + (["tradeoff.png"] if configs else [])
    if result.best is not None:
        for i, entry in enumerate(space.scenarios):
            name = "best.yaml" if i == 0 else f"best-{Path(entry).stem}.yaml"
            write_best(out / name, space, result.best, overrides[result.best.config_id], entry)
            written.append(name)
    if quiet:
        return
    print(
        format_summary(
            space, configs, trials=summary["trials"], ran=result.ran, wall_s=wall_s, workers=workers
        )
    )
    if not result.complete:
        print(f"{summary['trials'] - len(result.rows)} trial(s) not run yet: rerun with --resume")
    if result.best is None:
        print("no parameter set was accepted: no best.yaml written")
    timed = [r.metric for r in space.accept if r.metric.endswith("time_s")]
    if timed and parallel:
        print(
            f"note: {', '.join(timed)} was measured with trials running side by side; "
            "judge a rule on time with --workers 1 (or `mrcap bench`)"
        )
    print(f"wrote {', '.join(str(out / n) for n in written)}")


def _write_configs(path: Path, space: SweepSpace, configs: Sequence[ConfigSummary]) -> None:
    metrics = METRIC_KEYS[space.world]
    header = ["rank", "config_id", "accepted", "runs", "objective", *space.columns, *metrics]
    with atomic_write(path, "w") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        for rank, c in enumerate(configs, 1):
            writer.writerow(
                [
                    rank,
                    c.config_id,
                    _encode(c.accepted),
                    c.runs,
                    _encode(c.objective),
                    *(_encode(c.values.get(k)) for k in space.columns),
                    *(_encode(c.means.get(k)) for k in metrics),
                ]
            )


__all__ = ["RESULTS", "ResultsLog", "SweepResult", "columns", "run_sweep"]
