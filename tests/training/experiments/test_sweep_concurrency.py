"""Sweeps on one output folder: a lock, no duplicate rows, a trial-count limit, Ray shut down."""

from __future__ import annotations

import copy
import csv
import multiprocessing
import os

import pytest
import yaml
from filelock import FileLock

from mrcap_env.errors import UsageError
from training.cli.main import main
from training.experiments.sweep import run as sweep_module
from training.experiments.sweep.run import LOCK, RESULTS, ResultsLog, columns, run_sweep
from training.experiments.sweep.space import MAX_TRIALS, SpaceError
from training.experiments.sweep.space_file import load_space
from training.experiments.sweep.trials import METRIC_KEYS

SPACE = {
    "name": "two",
    "method": "fg",
    "scenarios": ["paper-exp1"],
    "seeds": 1,
    "parameters": {"planner": {"N": 10, "sigma_obstacle": [0.03, 0.1]}},
    "accept": {"collision": "== false"},
    "objective": {"metric": "avg_deviation_m", "mode": "min"},
}


def _space(tmp_path, data=SPACE):
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _rows(out):
    with open(out / RESULTS, newline="") as f:
        return list(csv.DictReader(f))


def test_a_held_folder_is_refused_at_once(tmp_path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with FileLock(out / LOCK):
        with pytest.raises(UsageError, match="in use by another mrcap sweep"):
            run_sweep(_space(tmp_path), out, backend="local", quiet=True)
    assert not (out / RESULTS).exists()
    run_sweep(_space(tmp_path), out, backend="local", quiet=True)
    assert len(_rows(out)) == 2


def _resume(space: str, out: str) -> int:
    return main(["sweep", space, "--out", out, "--resume", "--backend", "local", "--quiet"])


def test_two_resumed_sweeps_at_once_write_each_trial_once(tmp_path) -> None:
    data = copy.deepcopy(SPACE)
    data["seeds"] = 3
    space, out = str(_space(tmp_path, data)), str(tmp_path / "out")
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        codes = pool.starmap(_resume, [(space, out), (space, out)])
    assert sorted(codes) in ([0, 0], [0, 2])  # the second one waits its turn or is refused
    assert _resume(space, out) == 0
    ids = [r["trial_id"] for r in _rows(tmp_path / "out")]
    assert len(ids) == len(set(ids)) == 6


def test_rows_written_twice_count_once(tmp_path) -> None:
    space = load_space(_space(tmp_path), METRIC_KEYS["kinematic"])
    out = tmp_path / "out"
    run_sweep(space, out, backend="local", quiet=True)
    text = (out / RESULTS).read_text()
    header, *lines = text.splitlines(keepends=True)
    (out / RESULTS).write_text(header + "".join(lines * 3))
    log = ResultsLog(out / RESULTS, columns(space), resume=True)
    assert len(log.rows()) == 2
    log.append(log.rows()[0])
    assert (out / RESULTS).read_text().count("\n") == 7  # nothing appended
    result = run_sweep(space, out, backend="local", resume=True, quiet=True)
    assert len(result.rows) == 2 and result.ran == 0


@pytest.mark.parametrize(
    "parameters, seeds, count",
    [
        ({"N": {"values": list(range(5, 400))}, "Ts": {"linspace": [1, 9, 400]}}, 1, 158_000),
        ({"sigma_obstacle": {"logspace": [0.01, 1, 1000]}}, 200, 200_000),
        ({"N": {"values": list(range(5, 100))}, "Ts": {"linspace": [1, 9, 50]},
          "sigma_obstacle": {"logspace": [0.01, 1, 30]}}, 1, 142_500),
    ],
)  # fmt: skip
def test_huge_spaces_state_the_count_and_need_force(parameters, seeds, count, tmp_path) -> None:
    data = {**SPACE, "seeds": seeds, "parameters": {"planner": parameters}}
    path = _space(tmp_path, data)
    assert load_space(path).trial_count == count > MAX_TRIALS
    code = main(["sweep", str(path), "--out", str(tmp_path / "o"), "--backend", "local"])
    assert code == 2
    with pytest.raises(SpaceError, match=f"{count:,} trials"):
        run_sweep(path, tmp_path / "o", backend="local", quiet=True)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("key, value", [("sampler", {"kind": "random", "samples": 10**9}),
                                        ("seeds", 10**8)])  # fmt: skip
def test_huge_counts_are_refused_while_reading(key, value, tmp_path) -> None:
    data = {**SPACE, key: value}
    if key == "sampler":
        data["parameters"] = {"planner": {"sigma_obstacle": {"uniform": [0.01, 0.1]}}}
    with pytest.raises(SpaceError, match="MAX_TRIALS"):
        load_space(_space(tmp_path, data))


def test_an_interrupted_ray_sweep_shuts_ray_down(tmp_path, monkeypatch, capsys) -> None:
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        pytest.skip("a Ray of another test is connected")

    def interrupted(self, row):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_module.ResultsLog, "append", interrupted)
    argv = ["sweep", str(_space(tmp_path)), "--out", str(tmp_path / "o"), "--workers", "1"]
    assert main([*argv, "--quiet"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert not ray.is_initialized()
    assert os.path.exists(tmp_path / "o" / RESULTS)
