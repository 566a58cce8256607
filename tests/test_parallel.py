"""panther_drake.parallel: ordered, executor-independent results."""

import math

import pytest

from panther_drake.parallel import (
    default_workers,
    persistent_pool,
    run_tasks,
    shutdown_pools,
    task_seeds,
)


def _work(task):
    """A pure function of its input and seed (module level: picklable)."""
    import numpy as np

    index, seed = task
    rng = np.random.default_rng(seed)
    return index, float(rng.standard_normal(3).sum()), math.factorial(index % 12)


def _fail(task):
    if task == 3:
        raise RuntimeError("task 3 failed")
    return task


def test_task_seeds_are_deterministic_and_distinct():
    a, b = task_seeds(7, 20), task_seeds(7, 20)
    assert a == b
    assert len(set(a)) == 20
    assert task_seeds(8, 20) != a
    with pytest.raises(ValueError):
        task_seeds(1, -1)


def test_serial_and_processes_give_identical_ordered_results():
    tasks = list(zip(range(16), task_seeds(0, 16), strict=True))
    serial = run_tasks(_work, tasks, workers=1)
    pooled = run_tasks(_work, tasks, workers=2, progress=True)
    assert serial == pooled
    assert [r[0] for r in pooled] == list(range(16))


def test_on_result_sees_every_task():
    seen = {}
    run_tasks(_work, [(i, i) for i in range(5)], workers=2,
              on_result=lambda i, r: seen.__setitem__(i, r))
    assert sorted(seen) == list(range(5))
    assert all(seen[i][0] == i for i in seen)


def test_errors_and_bad_workers():
    with pytest.raises(RuntimeError, match="task 3"):
        run_tasks(_fail, range(5), workers=1)
    with pytest.raises(RuntimeError, match="task 3"):
        run_tasks(_fail, range(5), workers=2)
    with pytest.raises(ValueError):
        run_tasks(_work, [], workers=0)
    assert run_tasks(_work, [], workers=2) == []
    assert default_workers() >= 1


def test_persistent_pool_is_reused_and_gives_the_serial_results():
    tasks = list(zip(range(8), task_seeds(3, 8), strict=True))
    pool = persistent_pool(2)
    assert persistent_pool(2) is pool  # no new processes per call
    first = run_tasks(_work, tasks, executor=pool)
    pids = {p.pid for p in pool._processes.values()}
    again = run_tasks(_work, tasks, executor=persistent_pool(2))
    assert first == again == run_tasks(_work, tasks, workers=1)
    assert {p.pid for p in pool._processes.values()} == pids  # the same processes
    with pytest.raises(ValueError):
        persistent_pool(0)
    shutdown_pools()
    assert persistent_pool(2) is not pool
    shutdown_pools()
