"""Executors of sweep tasks: in this process, on a local process pool, or on a Dask cluster.

A task is one run; runs are grouped in continuation chains (in simulate mode every run is
its own chain). Every executor runs :func:`run_task` on each task, submitting the next run
of a chain when the previous one has finished (with its solution as the warm start), and
yields the results as runs finish, in whatever order; the sweep sorts them, and every run
is deterministic, so the table does not depend on the executor. The Dask executor connects
to ``--scheduler ADDRESS`` or starts a ``LocalCluster`` of worker processes bound to the
loopback interface (127.0.0.1) with no dashboard, and closes what it started.
"""

from __future__ import annotations

import io
import multiprocessing
import os
import re
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.studies.sweep_run import execute_run
from planner.studies.sweep_spec import EXECUTORS, RunSpec, SweepSpec
from planner.surfaces import signals


@dataclass(frozen=True)
class Chain:
    """Runs to execute in this order, each warm-started from the last solved one before it.

    ``warm`` is the stored solution (``.npz`` bytes) that the first run starts from. ``spec`` and
    ``runs`` are a sweep and its runs for :func:`run_task`, or whatever study and items another task
    function understands (a Monte Carlo study and its samples).
    """

    spec: SweepSpec | Any
    runs: tuple[RunSpec | Any, ...]
    warm: bytes | None = None


@dataclass(frozen=True)
class Task:
    """One run sent to a worker, with the solution (``.npz`` bytes) to warm-start it from."""

    spec: SweepSpec | Any
    run: RunSpec | Any
    warm: bytes | None = None


TaskResult = tuple[dict[str, Any], bytes | None, bytes | None]
"""Of one run: the record, its solution (optimize mode) and its trajectory CSV (if exported)."""


def trajectory_csv_bytes(traj: Any, rows: int) -> bytes:
    """The trajectory in the CSV columns of ``profile.csv``, at most ``rows`` evenly spaced rows."""
    from planner.surfaces.trajectory_csv import csv_columns, trajectory_table

    units = traj.formation.units
    table = trajectory_table(traj, units)
    keep = np.unique(np.linspace(0, table.shape[0] - 1, min(rows, table.shape[0])).round().astype(int))
    buf = io.StringIO()
    np.savetxt(buf, table[keep], delimiter=",", fmt="%.17g", header=",".join(csv_columns(traj.l.shape[1],
               traj.r.shape[2])), comments="")
    return buf.getvalue().encode()


def _solution_bytes(solution: Any) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = solution.save(Path(tmp) / "solution.npz")
        return Path(path).read_bytes()


def _load_solution(data: bytes) -> Any:
    from planner.solving.solution import Solution

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "warm.npz"
        path.write_bytes(data)
        return Solution.load(path)


def run_task(task: Task) -> TaskResult:
    """Execute one run (in a worker): the record, the solution bytes and the trajectory CSV bytes."""
    warm = _load_solution(task.warm) if task.warm is not None else None
    record, solution, traj = execute_run(task.spec, task.run, warm)
    signals.raise_if_interrupted(f"in run {task.run.run_id}")  # a CasADi solve swallows Ctrl-C
    record["solution_status"] = getattr(solution, "status", None)
    blob = _solution_bytes(solution) if solution is not None else None
    csv_bytes = None
    if task.spec.export_trajectories and traj is not None:
        csv_bytes = trajectory_csv_bytes(traj, task.spec.export_rows)
    return record, blob, csv_bytes


Submit = Callable[[Task], Any]
WaitAny = Callable[[list[Any]], Iterable[Any]]


def _drive(chains: Sequence[Chain], submit: Submit, wait_any: WaitAny) -> Iterator[TaskResult]:
    """Run every chain: its next run is submitted when the one before it has finished.

    Chains run concurrently; within a chain the warm start passes from run to run (the last
    optimal solution), which keeps the result independent of the executor and of timing.
    """
    position = [0] * len(chains)
    warm = [c.warm for c in chains]
    pending: dict[Any, int] = {}

    def launch(ci: int) -> None:
        chain = chains[ci]
        if position[ci] < len(chain.runs):
            pending[submit(Task(chain.spec, chain.runs[position[ci]], warm[ci]))] = ci

    for ci in range(len(chains)):
        launch(ci)
    while pending:
        for fut in wait_any(list(pending)):
            ci = pending.pop(fut)
            result = fut.result()
            record, blob, _ = result
            if blob is not None and record.get("solution_status") == "optimal":
                warm[ci] = blob
            position[ci] += 1
            launch(ci)
            yield result


class _Deferred:
    """A run that executes in this process when it is waited for (one at a time, in order)."""

    def __init__(self, fn: Callable[[Task], TaskResult], task: Task) -> None:
        self.fn, self.task = fn, task

    def result(self) -> TaskResult:
        return self.fn(self.task)


def _serial(chains: Sequence[Chain], fn: Callable[[Task], TaskResult]) -> Iterator[TaskResult]:
    return _drive(chains, lambda task: _Deferred(fn, task), lambda futures: futures[:1])


def _process(chains: Sequence[Chain], workers: int, fn: Callable[[Task], TaskResult]) -> Iterator[TaskResult]:
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        yield from _drive(chains, lambda task: pool.submit(fn, task),
                          lambda futures: wait(futures, return_when=FIRST_COMPLETED).done)
    except BaseException:
        for proc in list((getattr(pool, "_processes", None) or {}).values()):  # stop the runs in flight
            proc.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_parts(fn: Callable[[Task], TaskResult], spec: Any, run: Any, warm: bytes | None) -> TaskResult:
    """``fn`` on the task of these parts (a Dask worker gets ``spec`` once, by reference)."""
    return fn(Task(spec, run, warm))


def _dask(chains: Sequence[Chain], workers: int, scheduler: str | None,
          fn: Callable[[Task], TaskResult]) -> Iterator[TaskResult]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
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
    # Each distinct spec (a sweep, or a Monte Carlo study with its plan's solution, about 0.5 MB)
    # is sent to every worker once; the tasks carry a reference to it instead of a copy.
    scattered: dict[int, Any] = {}
    # Every submitted future joins one completion queue, which hands back those finished since the
    # last call; waiting on the whole pending list at every completion instead cost the client time
    # quadratic in the number of tasks (a Monte Carlo submits all its samples at once).
    finished = as_completed()

    def submit(task: Task) -> Any:
        key = id(task.spec)
        if key not in scattered:
            scattered[key] = client.scatter(task.spec, broadcast=True, hash=False)
        future = client.submit(_run_parts, fn, scattered[key], task.run, task.warm, pure=False)
        finished.add(future)
        return future

    try:
        yield from _drive(chains, submit, lambda futures: finished.next_batch(block=True))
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
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise InputError(f"--workers must lie in 1..{MAX_WORKERS}, not {workers}")
    if scheduler is not None:
        check_scheduler(scheduler)


MAX_WORKERS = 256
"""Most worker processes a sweep starts."""

_SCHEDULER = re.compile(r"^tcp://(?P<host>[A-Za-z0-9](?:[A-Za-z0-9.-]{0,251}[A-Za-z0-9])?|\[[0-9A-Fa-f:.]{2,45}\])"
                        r":(?P<port>[0-9]{1,5})$")


def check_scheduler(address: str) -> None:
    """Refuse a Dask scheduler address that is not ``tcp://HOST:PORT`` (port 1-65535).

    Other Dask protocols (``tls://`` needs certificates, ``inproc://`` a scheduler in this
    process, ``ucx://`` its own stack) are not set up by the sweep.
    """
    match = _SCHEDULER.match(address)
    if match is None or not 1 <= int(match.group("port")) <= 65535:
        raise InputError(f"--scheduler must be a TCP address tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786), "
                         f"not {address[:60]!r}")


def execute(chains: Sequence[Chain], executor: str = "process", workers: int | None = None,
            scheduler: str | None = None,
            fn: Callable[[Task], TaskResult] = run_task) -> Iterator[TaskResult]:
    """Yield the result of every run as it finishes.

    Parameters
    ----------
    chains
        The chains of runs (see :class:`Chain`); each run is one :class:`Task` for a worker.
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
    if not chains:
        return iter(())
    n = max(1, min(workers or os.cpu_count() or 1, len(chains)))
    if executor == "serial":
        return _serial(chains, fn)
    if executor == "process":
        return _process(chains, n, fn)
    return _dask(chains, n, scheduler, fn)
