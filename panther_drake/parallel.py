"""Task fan-out for long sweeps: local processes by default, a Dask cluster on request.

A sweep is a list of tasks and a pure function ``fn(task) -> result`` of
picklable inputs (a task that needs randomness carries its own seed, see
:func:`task_seeds`).  :func:`run_tasks` evaluates them with

- ``workers=1``: in this process, in order (no pool; the reference result),
- ``workers=N``: a ``concurrent.futures.ProcessPoolExecutor`` of N processes,
- ``scheduler="tcp://host:port"``: ``distributed.Client(address).get_executor()``,
- ``executor=...``: any ``concurrent.futures.Executor`` the caller owns,

and returns the results in task order, so the output is identical whichever
executor ran it.  A progress bar (stderr, :mod:`panther_drake.progress`) shows completed
tasks.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np

from panther_drake.progress import bar

__all__ = ["default_workers", "persistent_pool", "run_tasks", "shutdown_pools", "task_seeds"]


def default_workers() -> int:
    """Number of CPU cores available to this process (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def task_seeds(seed: int, n: int) -> list[int]:
    """``n`` independent 32-bit seeds derived from ``seed`` (numpy SeedSequence)."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(n)]


def _context():
    """``forkserver`` where the OS has it, else ``spawn``: never ``fork`` from this process,
    whose Drake, BLAS and numba threads a forked child would inherit half-held (Python
    3.12 warns about exactly that).  Each worker imports what its task needs once, so
    scripts that fan out need the usual ``if __name__ == "__main__":`` guard."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


_POOLS: dict[int, ProcessPoolExecutor] = {}


def persistent_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes kept alive for this process' lifetime.

    For many short fan-outs (e.g. the per-stance TO^1 of every planning run, tens of
    milliseconds of work each), where starting a pool per call would cost more than
    it saves.  Pass it to :func:`run_tasks` as ``executor``; it is shut down at exit
    (or by :func:`shutdown_pools`).  A pool whose worker died is replaced.
    """
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    workers = int(workers)
    pool = _POOLS.get(workers)
    if pool is not None and getattr(pool, "_broken", False):
        pool.shutdown(wait=False, cancel_futures=True)
        pool = None
    if pool is None:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=_context())
        _POOLS[workers] = pool
    return pool


def shutdown_pools() -> None:
    """Shuts down every :func:`persistent_pool`."""
    while _POOLS:
        _, pool = _POOLS.popitem()
        pool.shutdown(wait=True, cancel_futures=True)


atexit.register(shutdown_pools)


def run_tasks(fn: Callable[[Any], Any], tasks: Sequence[Any], *, workers: int | None = 1,
              scheduler: str | None = None, executor: Executor | None = None,
              progress: bool | None = None, desc: str = "tasks",
              on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
    """Evaluates ``fn`` on every task; returns the results in task order.

    Args:
        fn: a module-level (picklable) pure function.
        tasks: picklable inputs.
        workers: local processes; 1 runs in this process; None uses every core.
        scheduler: address of a Dask scheduler (``tcp://...``); overrides ``workers``.
        executor: an executor owned by the caller; overrides both.
        progress: show a bar (None: when :func:`panther_drake.progress.enabled` says so).
        on_result: called in this process as ``on_result(index, result)`` when each
            task completes (e.g. to checkpoint a resumable sweep).

    Raises:
        ValueError: for ``workers < 1``; the first exception a task raised otherwise.
    """
    tasks = list(tasks)
    if workers is None:
        workers = default_workers()
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    with bar(len(tasks), desc, unit="task", show=progress) as progress_bar:
        return _run(fn, tasks, int(workers), scheduler, executor, on_result, progress_bar)


def _run(fn, tasks: list, workers: int, scheduler: str | None, executor: Executor | None,
         on_result, progress_bar) -> list[Any]:
    """:func:`run_tasks` after its checks, with its bar."""
    results: list[Any] = [None] * len(tasks)

    def done(i: int, result: Any) -> None:
        results[i] = result
        if on_result is not None:
            on_result(i, result)
        progress_bar.update(1)

    if executor is None and scheduler is None and workers == 1:
        for i, task in enumerate(tasks):
            done(i, fn(task))
        return results
    owned = None
    client = None
    if executor is None:
        if scheduler is not None:
            try:
                from distributed import Client
            except ImportError as e:
                raise ValueError("--scheduler needs the 'distributed' package "
                                 "(pip install distributed)") from e
            client = Client(scheduler)
            executor = client.get_executor()
        else:
            owned = ProcessPoolExecutor(max_workers=workers, mp_context=_context())
            executor = owned
    try:
        futures = {executor.submit(fn, task): i for i, task in enumerate(tasks)}
        for fut in as_completed(futures):
            done(futures[fut], fut.result())
    finally:
        if owned is not None:
            owned.shutdown(wait=True, cancel_futures=True)
        if client is not None:
            client.close()
    return results
