"""Run independent tasks here, in local worker processes or on Ray; one backend for every command.

`run_tasks(fn, context, items)` calls ``fn(context, item)`` for every item and yields
``(index, result)``. ``backend="local"`` runs them one after another in this process (for
debugging, and as the reference for timing), or with ``workers`` > 1 in that many spawned
processes of this machine. ``"ray"`` submits each as a Ray task (one CPU each) to a local Ray
started with ``workers`` CPUs (default: every core), to the cluster at ``address``, or to the
Ray this process is already connected to. This module only keeps a bounded number of tasks in
flight (Ray's "limit pending tasks with `ray.wait`" pattern), so results stream back in
completion order (or in item order with ``ordered=True``), and an interrupted run, or a
caller that stops iterating, cancels what is still queued. ``context`` is sent once to each
worker (Ray: put in its object store once) and shared by every task.

Each result is a function of its item alone, so what a caller builds from the results does not
depend on the backend or the worker count. Workers that need setup (one torch thread, an env
built once) get it from ``initializer(context)``, called in each worker process before it runs
a task.

The project must be importable on every Ray worker (installed on each node of a cluster).
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from multiprocessing import get_context
from typing import Any, Literal, TypeVar

from mrcap_env.errors import UsageError

C = TypeVar("C")
T = TypeVar("T")
R = TypeVar("R")
Backend = Literal["local", "ray"]
BACKENDS = ("local", "ray")
_AUTH_LOGGER = "ray._private.authentication.authentication_token_setup"
_started_here = False
"""Whether `ray_session` started (or joined) the Ray this process is connected to."""


class RayMissingError(UsageError, RuntimeError):
    """The Ray backend was asked for, but Ray is not installed."""


def run_tasks(
    fn: Callable[[C, T], R],
    context: C,
    items: Sequence[T],
    *,
    backend: Backend = "ray",
    address: str | None = None,
    workers: int | None = None,
    initializer: Callable[[C], None] | None = None,
    ordered: bool = False,
) -> Iterator[tuple[int, R]]:
    """Yield ``(index, fn(context, items[index]))`` for every item.

    Args:
        fn: A module-level function (it is pickled by reference).
        context: Shared read-only argument.
        items: One task each.
        backend: ``"local"`` (this process, or ``workers`` local processes) or ``"ray"``.
        address: Ray cluster address (``"auto"``, ``"ray://host:10001"``, ...); None starts a
            local Ray unless this process is already connected to one.
        workers: Tasks run at once. ``"local"``: processes (default 1: this process). Local
            Ray: its CPU count (default: every core). Existing Ray: a cap on the tasks in
            flight (default: no cap beyond the cluster's CPUs).
        initializer: A module-level function of `context` that sets up a worker process: run
            once in each local worker process, before each task on Ray (which has no worker
            hook, so it must be cheap to repeat), never in this process.
        ordered: Yield in the order of `items` rather than of completion.

    Raises:
        ValueError: An unknown backend, a bad worker count, or an address without Ray.
        RayMissingError: Ray is not installed (``pip install 'mrcap-gym[sweep]'``).
    """
    if backend not in BACKENDS:
        raise UsageError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if workers is not None and workers < 1:
        raise UsageError(f"workers must be >= 1, got {workers}")
    if backend == "local":
        if address is not None:
            raise UsageError("backend 'local' runs on this machine: no Ray address")
        if workers in (None, 1):
            for index, item in enumerate(items):
                yield index, fn(context, item)
            return
        tasks = _process_tasks(fn, context, items, workers, initializer)
    else:
        tasks = _ray_tasks(fn, context, items, address, workers, initializer)
    yield from _in_order(tasks) if ordered else tasks


def _in_order(tasks: Iterator[tuple[int, R]]) -> Iterator[tuple[int, R]]:
    """`tasks` (index, result) pairs of indices 0, 1, ... in any order, yielded in order."""
    waiting: dict[int, R] = {}
    following = 0
    try:
        for index, result in tasks:
            waiting[index] = result
            while following in waiting:
                yield following, waiting.pop(following)
                following += 1
    finally:
        tasks.close()  # type: ignore[attr-defined]


_CONTEXT: Any = None


def _start_worker(initializer: Callable[[Any], None] | None, context: Any) -> None:
    global _CONTEXT
    _CONTEXT = context
    if initializer is not None:
        initializer(context)


def _call_in_worker(fn: Callable[[Any, T], R], item: T) -> R:
    return fn(_CONTEXT, item)


def _process_tasks(
    fn: Callable[[C, T], R],
    context: C,
    items: Sequence[T],
    workers: int,
    initializer: Callable[[C], None] | None,
) -> Iterator[tuple[int, R]]:
    """`workers` spawned processes; two tasks per process in flight, results as they finish."""
    pool = ProcessPoolExecutor(
        workers,
        mp_context=get_context("spawn"),
        initializer=_start_worker,
        initargs=(initializer, context),
    )
    queue = iter(enumerate(items))
    pending: dict[Future, int] = {}
    try:
        while True:
            for index, item in queue:
                pending[pool.submit(_call_in_worker, fn, item)] = index
                if len(pending) >= 2 * workers:
                    break
            if not pending:
                return
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield pending.pop(future), future.result()
    finally:
        for future in pending:  # interrupted, stopped early, or a task raised
            future.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _ray_call(fn: Callable[[C, T], R], initializer: Callable[[C], None], context: C, item: T) -> R:
    """A Ray task that sets its worker up first."""
    initializer(context)
    return fn(context, item)


def _ray_tasks(
    fn: Callable[[C, T], R],
    context: C,
    items: Sequence[T],
    address: str | None,
    workers: int | None,
    initializer: Callable[[C], None] | None,
) -> Iterator[tuple[int, R]]:
    ray = import_ray()
    with ray_session(address, workers):
        if initializer is None:
            remote = ray.remote(num_cpus=1)(fn)
            submit = remote.remote
        else:
            remote = ray.remote(num_cpus=1)(_ray_call)

            def submit(shared: Any, item: T) -> Any:
                return remote.remote(fn, initializer, shared, item)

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
                    pending[submit(shared, item)] = index
                    if len(pending) >= window:
                        break
                if not pending:
                    return
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    yield index, ray.get(ref)
        finally:
            # interrupted, or a task raised: drop what is queued (unless Ray is down already,
            # when a cancel would start a new Ray)
            for ref in pending if ray.is_initialized() else ():
                ray.cancel(ref)


@contextmanager
def ray_session(address: str | None = None, workers: int | None = None) -> Iterator[None]:
    """Be connected to Ray inside the block; start (or join) it here only if not connected.

    Ray started (or joined) here is shut down at the end; a connection made before is kept.
    The SIGTERM handler from before `ray.init` is put back, so that a command's own handling
    (`training.cli.main`: SIGTERM as Ctrl-C) shuts Ray down too.

    Args:
        address: Cluster address; None starts a local Ray with ``workers`` CPUs (default:
            every core), without the dashboard.
        workers: CPUs of a local Ray.
    """
    global _started_here
    ray = import_ray()
    if ray.is_initialized():
        yield
        return
    _started_here = True
    handler = signal.getsignal(signal.SIGTERM)  # ray.init replaces it with a hard exit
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
    if handler is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        shutdown_ray()


def shutdown_ray() -> None:
    """Shut down the Ray that `ray_session` started, if it is still up; else do nothing.

    `ray_session` does this when its block ends; a command calls it again on its way out, since
    a generator interrupted mid-iteration runs its `finally` only when it is collected.
    """
    global _started_here
    if not _started_here:
        return
    _started_here = False
    import ray

    if ray.is_initialized():
        ray.shutdown()


def import_ray() -> Any:
    """The `ray` module, or a `RayMissingError` that says how to install it."""
    try:
        import ray
    except ImportError as error:
        raise RayMissingError(
            "the Ray backend needs Ray: pip install 'mrcap-gym[sweep]' (or ray==2.60.0)"
        ) from error
    return ray


__all__ = [
    "BACKENDS",
    "Backend",
    "RayMissingError",
    "import_ray",
    "ray_session",
    "run_tasks",
    "shutdown_ray",
]
