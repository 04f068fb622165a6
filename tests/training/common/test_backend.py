"""The one parallel backend: the same results here, in local processes, in order or not."""

from __future__ import annotations

import os
import time

import pytest

from mrcap_env.errors import UsageError
from training.common import backend
from training.common.backend import RayMissingError, run_tasks

_SETUP: dict[str, int] = {}


def _square(offset: int, item: int) -> tuple[int, int, int]:
    """item^2 + offset, this process's id and its setups; later items finish first."""
    time.sleep(0.02 * (item % 3 == 0))
    return item * item + offset, os.getpid(), _SETUP.get("calls", 0)


def _setup(offset: int) -> None:
    _SETUP["calls"] = _SETUP.get("calls", 0) + 1
    _SETUP["offset"] = offset


def _fail(_: None, item: int) -> int:
    if item == 2:
        raise KeyError(item)
    return item


def test_local_runs_here_in_order_without_the_initializer() -> None:
    out = list(run_tasks(_square, 1, [3, 1, 2], backend="local", initializer=_setup))
    assert [(i, r[0]) for i, r in out] == [(0, 10), (1, 2), (2, 5)]
    assert {r[1] for _, r in out} == {os.getpid()} and "calls" not in _SETUP


def test_processes_give_the_serial_results() -> None:
    items = list(range(8))
    serial = dict(run_tasks(_square, 1, items, backend="local"))
    parallel = list(run_tasks(_square, 1, items, backend="local", workers=2, initializer=_setup))
    assert {i: r[0] for i, r in parallel} == {i: r[0] for i, r in serial.items()}
    assert all(r[1] != os.getpid() for _, r in parallel)  # ran in the workers
    assert all(r[2] == 1 for _, r in parallel)  # each worker set up once


def test_ordered_yields_in_item_order_and_stops_early() -> None:
    tasks = run_tasks(_square, 0, list(range(20)), backend="local", workers=2, ordered=True)
    taken = []
    for index, result in tasks:
        taken.append((index, result[0]))
        if index == 4:
            break
    tasks.close()
    assert taken == [(i, i * i) for i in range(5)]


def test_an_error_in_a_worker_reaches_the_caller() -> None:
    with pytest.raises(KeyError):
        list(run_tasks(_fail, None, [0, 1, 2, 3], backend="local", workers=2))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"backend": "dask"}, "backend must be one of"),
        ({"backend": "local", "workers": 0}, "workers must be >= 1"),
        ({"backend": "local", "address": "auto"}, "no Ray address"),
    ],
)
def test_bad_settings_are_user_errors(kwargs, message) -> None:
    with pytest.raises(UsageError, match=message):
        list(run_tasks(_square, 0, [1], **kwargs))


def test_missing_ray_is_a_user_error(monkeypatch) -> None:
    import builtins

    real = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(RayMissingError, match="pip install") as info:
        backend.import_ray()
    assert isinstance(info.value, UsageError) and isinstance(info.value, RuntimeError)
