"""Executors of sweep tasks: in this process, on a local process pool, or on a Dask cluster.

A task is one stretch of a continuation chain (in simulate mode: one run). Every executor
runs :func:`run_task` on each task and yields the results as tasks finish, in whatever
order; the sweep sorts them, and every run is deterministic, so the table does not depend
on the executor. The Dask executor connects to ``--scheduler ADDRESS`` or starts a
``LocalCluster`` of worker processes bound to the loopback interface (127.0.0.1) with no
dashboard, and closes what it started.
"""

from __future__ import annotations

import multiprocessing
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.errors import InputError
from planner.planning.sweep_run import execute_run
from planner.planning.sweep_spec import RunSpec, SweepSpec

EXECUTORS = ("serial", "process", "dask")


@dataclass(frozen=True)
class Task:
    """Runs to execute in order; ``warm`` is the stored solution (``.npz`` bytes) to start the first from."""

    spec: SweepSpec
    runs: tuple[RunSpec, ...]
    warm: bytes | None = None


TaskResult = list[tuple[dict[str, Any], bytes | None]]


def _solution_bytes(solution: Any) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = solution.save(Path(tmp) / "solution.npz")
        return Path(path).read_bytes()


def _load_solution(data: bytes) -> Any:
    from planner.planning.solution import Solution

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "warm.npz"
        path.write_bytes(data)
        return Solution.load(path)


def run_task(task: Task) -> TaskResult:
    """Execute a task: each run warm-starts from the last solved one before it (optimize mode)."""
    warm = _load_solution(task.warm) if task.warm is not None else None
    out: TaskResult = []
    for run in task.runs:
        record, solution = execute_run(task.spec, run, warm)
        blob = None
        record["solution_status"] = getattr(solution, "status", None)
        if solution is not None:
            blob = _solution_bytes(solution)
            if getattr(solution, "status", "") == "optimal":
                warm = solution
        out.append((record, blob))
    return out


def _serial(tasks: Sequence[Task], fn: Callable[[Task], TaskResult]) -> Iterator[TaskResult]:
    for task in tasks:
        yield fn(task)


def _process(tasks: Sequence[Task], workers: int, fn: Callable[[Task], TaskResult]) -> Iterator[TaskResult]:
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(fn, t) for t in tasks]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def _dask(tasks: Sequence[Task], workers: int, scheduler: str | None,
          fn: Callable[[Task], TaskResult]) -> Iterator[TaskResult]:
    try:
        from dask.distributed import Client, LocalCluster
        from dask.distributed import as_completed as dask_completed
    except ImportError as exc:  # pragma: no cover - dask is a declared dependency
        raise InputError("--executor dask needs dask[distributed]; install it or use --executor process"
                         ) from exc
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=40)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=10)
        except OSError as exc:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler!r} ({exc}); "
                             "check --scheduler") from None
    try:
        futures = [client.submit(fn, t, pure=False) for t in tasks]
        for fut in dask_completed(futures):
            yield fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def check_options(executor: str, workers: int | None, scheduler: str | None) -> None:
    """Reject an unknown executor, a worker count below 1 or a scheduler without Dask."""
    if executor not in EXECUTORS:
        raise InputError(f"unknown executor {executor!r}; expected one of {', '.join(EXECUTORS)}")
    if scheduler is not None and executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1, not {workers}")


def execute(tasks: Sequence[Task], executor: str = "process", workers: int | None = None,
            scheduler: str | None = None,
            fn: Callable[[Task], TaskResult] = run_task) -> Iterator[TaskResult]:
    """Yield the result of every task as it finishes.

    Parameters
    ----------
    tasks
        The tasks (see :class:`Task`).
    executor
        ``"serial"``, ``"process"`` (default) or ``"dask"``.
    workers
        Worker processes (default: the number of CPUs, at most the number of tasks).
    scheduler
        Address of a running Dask scheduler (``dask`` only); without it a local cluster is started.
    fn
        The task function (a module-level callable, so that it can be sent to workers).
    """
    check_options(executor, workers, scheduler)
    if not tasks:
        return iter(())
    n = max(1, min(workers or os.cpu_count() or 1, len(tasks)))
    if executor == "serial":
        return _serial(tasks, fn)
    if executor == "process":
        return _process(tasks, n, fn)
    return _dask(tasks, n, scheduler, fn)
