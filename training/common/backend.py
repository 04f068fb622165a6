"""Run independent tasks in this process or on Ray, yielding results as they finish.

`run_tasks(fn, context, items)` calls ``fn(context, item)`` for every item. ``backend="local"``
runs them one after another here (for debugging, and as the reference for timing). ``"ray"``
submits each as a Ray task (one CPU each) to a local Ray started with ``workers`` CPUs (default:
every core), to the cluster at ``address``, or to the Ray this process is already connected to.
Ray schedules the tasks; this module only keeps a bounded number in flight
(Ray's "limit pending tasks with `ray.wait`" pattern), so results stream back in completion
order and an interrupted run cancels what is still queued. ``context`` is put in Ray's object
store once and shared by every task.

The project must be importable on every Ray worker (installed on each node of a cluster).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Literal, TypeVar

C = TypeVar("C")
T = TypeVar("T")
R = TypeVar("R")
Backend = Literal["local", "ray"]
BACKENDS = ("local", "ray")
_AUTH_LOGGER = "ray._private.authentication.authentication_token_setup"


def run_tasks(
    fn: Callable[[C, T], R],
    context: C,
    items: Sequence[T],
    *,
    backend: Backend = "ray",
    address: str | None = None,
    workers: int | None = None,
) -> Iterator[tuple[int, R]]:
    """Yield ``(index, fn(context, items[index]))`` for every item, in completion order.

    Args:
        fn: A module-level function (Ray pickles it by reference).
        context: Shared read-only argument.
        items: One task each.
        backend: ``"local"`` (this process, in order) or ``"ray"``.
        address: Ray cluster address (``"auto"``, ``"ray://host:10001"``, ...); None starts a
            local Ray unless this process is already connected to one.
        workers: Tasks run at once. Local Ray: its CPU count (default: every core). Existing
            Ray: a cap on the tasks in flight (default: no cap beyond the cluster's CPUs).
            ``backend="local"``: must be None or 1.

    Raises:
        ValueError: An unknown backend or a bad worker count.
        RuntimeError: Ray is not installed (``pip install 'mrcap-gym[sweep]'``).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if backend == "local":
        if workers not in (None, 1) or address is not None:
            raise ValueError("backend 'local' runs one task at a time here: no workers/address")
        for index, item in enumerate(items):
            yield index, fn(context, item)
        return
    yield from _ray_tasks(fn, context, items, address, workers)


def _ray_tasks(
    fn: Callable[[C, T], R],
    context: C,
    items: Sequence[T],
    address: str | None,
    workers: int | None,
) -> Iterator[tuple[int, R]]:
    ray = import_ray()
    with ray_session(address, workers):
        remote = ray.remote(num_cpus=1)(fn)
        shared = ray.put(context)
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        # Two per CPU keep every worker busy while the driver handles a result; a smaller
        # `workers` than the CPUs is enforced by the window itself.
        window = workers if workers is not None and workers < cpus else 2 * cpus
        queue = iter(enumerate(items))
        pending: dict[Any, int] = {}
        try:
            while True:
                for index, item in queue:
                    pending[remote.remote(shared, item)] = index
                    if len(pending) >= window:
                        break
                if not pending:
                    return
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    yield index, ray.get(ref)
        finally:
            for ref in pending:  # interrupted, or a task raised: drop what is queued
                ray.cancel(ref)


@contextmanager
def ray_session(address: str | None = None, workers: int | None = None) -> Iterator[None]:
    """Be connected to Ray inside the block; start (or join) it here only if not connected.

    Ray started (or joined) here is shut down at the end; a connection made before is kept.

    Args:
        address: Cluster address; None starts a local Ray with ``workers`` CPUs (default:
            every core), without the dashboard.
        workers: CPUs of a local Ray.
    """
    ray = import_ray()
    if ray.is_initialized():
        yield
        return
    if address is not None:
        ray.init(address=address, logging_level=logging.WARNING)
    else:
        # Ray's default token authentication stays on; only its notice that it is on is muted.
        logging.getLogger(_AUTH_LOGGER).setLevel(logging.ERROR)
        ray.init(
            num_cpus=workers or os.cpu_count() or 1,
            include_dashboard=False,
            logging_level=logging.WARNING,
        )
    try:
        yield
    finally:
        ray.shutdown()


def import_ray() -> Any:
    """The `ray` module, or a RuntimeError that says how to install it."""
    try:
        import ray
    except ImportError as error:
        raise RuntimeError(
            "the Ray backend needs Ray: pip install 'mrcap-gym[sweep]' (or ray==2.60.0)"
        ) from error
    return ray


__all__ = ["BACKENDS", "Backend", "import_ray", "ray_session", "run_tasks"]
