"""Executors: where repetitions run. Every executor yields the same RepResults.

- ``inline``: in this process (``--workers 1``), simplest to debug.
- ``processes``: a local process pool (``--workers K``, the default). Each
  repetition is a pure function of its Job, so the rows do not depend on K
  or on the completion order (the store sorts them).
- ``threads``: K threads (``--llm-concurrency K``): LLM runs wait on the
  network, so threads keep K requests in flight without K processes.
- ``dask``: a dask.distributed cluster (``--dask-scheduler ADDRESS``); the
  workers must have the same `vah` installed. Same Jobs, same rows.

Results are yielded as they complete so the sweep can commit each at once.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import (
    Executor,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
    as_completed,
)

from vah import tune_gc
from vah.errors import ExperimentError
from vah.experiments.worker import Job, RepResult, run_repetition


def _pool_results(ex: Executor, jobs: Sequence[Job]) -> Iterator[RepResult]:
    futs: list[Future] = [ex.submit(run_repetition, j) for j in jobs]
    try:
        for f in as_completed(futs):
            yield f.result()
    finally:
        # on an error or an interrupt, do not start what is still queued
        for f in futs:
            f.cancel()


def run_inline(jobs: Sequence[Job]) -> Iterator[RepResult]:
    for j in jobs:
        yield run_repetition(j)


def run_processes(jobs: Sequence[Job], workers: int) -> Iterator[RepResult]:
    # forkserver: no fork of a process that already runs threads (progress bar, dask)
    ctx = (
        mp.get_context("forkserver")
        if "forkserver" in mp.get_all_start_methods()
        else mp.get_context("spawn")
    )
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=tune_gc)
    try:
        yield from _pool_results(ex, jobs)
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def run_threads(jobs: Sequence[Job], threads: int) -> Iterator[RepResult]:
    ex = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="vah-llm")
    try:
        yield from _pool_results(ex, jobs)
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def run_dask(
    jobs: Sequence[Job], address: str, in_flight: int | None = None, timeout: float = 30.0
) -> Iterator[RepResult]:
    """Send the jobs to a dask.distributed scheduler; at most ``in_flight`` at once when given."""
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError as err:  # pragma: no cover - dask is a dependency
        raise ExperimentError(f"--dask-scheduler needs dask.distributed: {err}") from None
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except OSError as err:
        raise ExperimentError(f"cannot reach the dask scheduler at {address}: {err}") from None
    try:
        todo = list(jobs)
        window = in_flight or len(todo) or 1
        first, todo = todo[:window], todo[window:]
        # pure=False: two jobs never share a key even when equal; run_repetition is imported
        # by name on workers
        seq = dask_completed(client.map(run_repetition, first, pure=False), loop=client.loop)
        for fut in seq:
            res = fut.result()
            fut.release()
            if todo:
                seq.add(client.submit(run_repetition, todo.pop(0), pure=False))
            yield res
    finally:
        client.close()


def map_ordered(fn: Callable, items: Sequence, workers: int = 1) -> list:
    """``[fn(x) for x in items]`` over a local process pool (the sweep's, forkserver), results
    in submission order, so a caller's next step never depends on which finished first.
    ``fn`` must be a module-level function of picklable arguments. One worker (or one item)
    runs inline."""
    if workers <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    ex = _shared_pool(workers)
    return list(ex.map(fn, items))


_POOLS: dict[int, ProcessPoolExecutor] = {}


def _shared_pool(workers: int) -> ProcessPoolExecutor:
    """One pool per worker count for the process's lifetime: a search maps many small
    batches, and a fresh pool (and its workers' scenario caches) per batch would dominate."""
    ex = _POOLS.get(workers)
    if ex is None:
        ctx = (
            mp.get_context("forkserver")
            if "forkserver" in mp.get_all_start_methods()
            else mp.get_context("spawn")
        )
        ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=tune_gc)
        _POOLS[workers] = ex
    return ex


def execute(
    jobs: Sequence[Job],
    workers: int = 1,
    dask_scheduler: str | None = None,
    llm_concurrency: int | None = None,
    dask_timeout: float = 30.0,
) -> Iterator[RepResult]:
    """Pick the executor the settings ask for and yield every finished repetition."""
    if not jobs:
        return iter(())
    if dask_scheduler:
        return run_dask(jobs, dask_scheduler, llm_concurrency, dask_timeout)
    if llm_concurrency:
        return run_threads(jobs, llm_concurrency)
    if workers <= 1 or len(jobs) == 1:
        return run_inline(jobs)
    return run_processes(jobs, min(workers, len(jobs)))
